# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_08.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_08"
description: "dense clutter, 21 % of the area blocked"
start: [6.73, 6.72, 0.683]
goal: [29.34, 30.51]
moving_obstacles: []
