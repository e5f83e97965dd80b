# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_06.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_06"
description: "dense clutter, 13 % of the area blocked"
start: [6.7, 5.12, 0.458]
goal: [29.26, 30.9]
moving_obstacles: []
