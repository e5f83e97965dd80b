# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_03"
description: "dense clutter, 22 % of the area blocked"
start: [6.69, 8.02, 1.046]
goal: [28.36, 30.65]
moving_obstacles: []
