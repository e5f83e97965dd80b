# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "blocking_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "blocking_04"
description: "distant 13 m wall across the direct line (Fig. 2a)"
start: [5.0, 24.63, 0.0]
goal: [35.0, 24.29]
moving_obstacles: []
