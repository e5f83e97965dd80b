# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_07"
description: "dense clutter, 17 % of the area blocked"
start: [6.68, 7.96, 1.115]
goal: [28.79, 28.3]
moving_obstacles: []
