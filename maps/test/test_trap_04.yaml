# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_trap_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_trap_04"
description: "dense clutter with a pocket on the direct line (Fig. 2b)"
start: [5.0, 15.01, 0.0]
goal: [35.0, 11.59]
moving_obstacles: []
