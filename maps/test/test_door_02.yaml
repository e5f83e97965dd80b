# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_door_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_door_02"
description: "3 walls with one narrow door each"
start: [5.0, 19.73, 0.0]
goal: [35.0, 22.2]
moving_obstacles: []
