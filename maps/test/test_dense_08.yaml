# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_08.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_08"
description: "dense clutter, 18 % of the area blocked"
start: [5.09, 9.0, 0.206]
goal: [29.55, 28.72]
moving_obstacles: []
