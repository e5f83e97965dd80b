# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_ushape_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_ushape_01"
description: "U-shaped dead end 4.1 m deep on the direct line"
start: [5.0, 21.63, 0.0]
goal: [35.0, 21.85]
moving_obstacles: []
