# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "corridor_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "corridor_04"
description: "long corridors and intersections with stubs"
start: [2.59, 2.83, 0.0]
goal: [2.59, 36.63]
moving_obstacles: []
