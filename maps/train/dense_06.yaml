# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_06.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_06"
description: "dense clutter, 14 % of the area blocked"
start: [5.83, 8.65, 1.017]
goal: [29.71, 28.97]
moving_obstacles: []
