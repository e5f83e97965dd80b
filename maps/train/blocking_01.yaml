# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "blocking_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "blocking_01"
description: "distant 12 m wall across the direct line (Fig. 2a)"
start: [5.0, 23.26, 0.0]
goal: [35.0, 27.09]
moving_obstacles: []
