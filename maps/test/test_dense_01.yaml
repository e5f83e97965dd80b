# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_01"
description: "dense clutter, 12 % of the area blocked"
start: [6.46, 8.7, 0.416]
goal: [29.63, 30.5]
moving_obstacles: []
