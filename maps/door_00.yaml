# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "door_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "door_00"
description: "3 walls with one narrow door each"
start: [4.0, 23.45, 0.0]
goal: [36.0, 25.9]
moving_obstacles: []
