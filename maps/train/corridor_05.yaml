# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "corridor_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "corridor_05"
description: "long corridors and intersections with stubs"
start: [3.69, 2.8, 0.0]
goal: [37.58, 2.8]
moving_obstacles: []
