# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "ushape_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "ushape_00"
description: "U-shaped dead end 5.4 m deep on the direct line"
start: [5.0, 17.15, 0.0]
goal: [35.0, 17.42]
moving_obstacles: []
