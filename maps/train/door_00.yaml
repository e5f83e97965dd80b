# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "door_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "door_00"
description: "2 walls with one narrow door each"
start: [5.0, 21.61, 0.0]
goal: [35.0, 23.5]
moving_obstacles: []
