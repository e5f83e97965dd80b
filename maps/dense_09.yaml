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
start: [3.6, 3.63, 0.728]
goal: [35.54, 32.06]
moving_obstacles: []
