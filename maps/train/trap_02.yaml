# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "trap_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "trap_02"
description: "dense clutter with a pocket on the direct line (Fig. 2b)"
start: [5.0, 17.42, 0.0]
goal: [35.0, 13.6]
moving_obstacles: []
