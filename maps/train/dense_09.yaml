# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_09.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_09"
description: "dense clutter, 21 % of the area blocked"
start: [5.6, 5.5, 0.734]
goal: [29.54, 27.05]
moving_obstacles: []
