# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_03"
description: "dense clutter, 17 % of the area blocked"
start: [7.1, 6.2, 0.756]
goal: [29.08, 30.35]
moving_obstacles: []
