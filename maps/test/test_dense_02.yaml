# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_02"
description: "dense clutter, 18 % of the area blocked"
start: [7.6, 5.73, 0.74]
goal: [30.45, 30.82]
moving_obstacles: []
