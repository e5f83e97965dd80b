# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_04"
description: "dense clutter, 18 % of the area blocked"
start: [6.13, 7.13, 1.181]
goal: [30.03, 30.79]
moving_obstacles: []
