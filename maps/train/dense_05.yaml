# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_05"
description: "dense clutter, 13 % of the area blocked"
start: [6.53, 5.43, 0.652]
goal: [28.93, 27.17]
moving_obstacles: []
