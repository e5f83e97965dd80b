# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "corridor_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "corridor_02"
description: "long corridors and intersections with stubs"
start: [2.25, 3.66, 0.0]
goal: [30.0, 6.0]
moving_obstacles: []
