# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "dense_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "dense_03"
description: "dense clutter, 22 % of the area blocked"
start: [4.69, 6.77, 1.026]
goal: [34.36, 36.56]
moving_obstacles: []
