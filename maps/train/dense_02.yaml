# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_02"
description: "dense clutter, 14 % of the area blocked"
start: [6.24, 6.21, 1.084]
goal: [29.33, 30.9]
moving_obstacles: []
