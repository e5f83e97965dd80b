# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_01"
description: "dense clutter, 14 % of the area blocked"
start: [6.65, 8.97, 0.325]
goal: [30.78, 29.84]
moving_obstacles: []
