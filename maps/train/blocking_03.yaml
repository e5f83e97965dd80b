# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "blocking_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "blocking_03"
description: "distant 12 m wall across the direct line (Fig. 2a)"
start: [5.0, 21.43, 0.0]
goal: [35.0, 17.81]
moving_obstacles: []
