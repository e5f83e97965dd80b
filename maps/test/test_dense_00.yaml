# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_00"
description: "dense clutter, 20 % of the area blocked"
start: [5.36, 6.05, 1.046]
goal: [28.74, 30.26]
moving_obstacles: []
