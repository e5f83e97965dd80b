# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_07"
description: "dense clutter, 14 % of the area blocked"
start: [6.76, 8.76, 0.709]
goal: [28.63, 30.59]
moving_obstacles: []
