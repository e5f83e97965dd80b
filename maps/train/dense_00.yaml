# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_00"
description: "dense clutter, 20 % of the area blocked"
start: [5.89, 8.53, 0.328]
goal: [30.82, 29.86]
moving_obstacles: []
