# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_blocking_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_blocking_01"
description: "distant 18 m wall across the direct line (Fig. 2a)"
start: [5.0, 19.17, 0.0]
goal: [35.0, 16.72]
moving_obstacles: []
