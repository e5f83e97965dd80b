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
start: [4.73, 5.15, 0.667]
goal: [35.34, 36.39]
moving_obstacles: []
