# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_05"
description: "dense clutter, 16 % of the area blocked"
start: [7.66, 8.73, 0.33]
goal: [29.67, 27.13]
moving_obstacles: []
