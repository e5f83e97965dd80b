# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_blocking_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_blocking_04"
description: "distant 14 m wall across the direct line (Fig. 2a)"
start: [5.0, 24.88, 0.0]
goal: [35.0, 28.09]
moving_obstacles: []
