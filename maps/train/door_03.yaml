# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "door_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "door_03"
description: "2 walls with one narrow door each"
start: [5.0, 23.42, 0.0]
goal: [35.0, 20.58]
moving_obstacles: []
