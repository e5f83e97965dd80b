# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_dense_09.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_dense_09"
description: "dense clutter, 15 % of the area blocked"
start: [7.56, 8.25, 0.74]
goal: [28.58, 27.96]
moving_obstacles: []
