# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "blocking_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "blocking_02"
description: "distant 17 m wall across the direct line (Fig. 2a)"
start: [5.0, 21.6, 0.0]
goal: [35.0, 18.61]
moving_obstacles: []
