# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_04"
description: "dense clutter, 17 % of the area blocked"
start: [5.24, 6.96, 0.738]
goal: [30.41, 29.8]
moving_obstacles: []
