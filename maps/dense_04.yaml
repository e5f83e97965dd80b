# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_04"
description: "dense clutter, 21 % of the area blocked"
start: [3.51, 3.18, 0.945]
goal: [36.22, 34.53]
moving_obstacles: []
