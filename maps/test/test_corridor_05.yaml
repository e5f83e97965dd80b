# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_corridor_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_corridor_05"
description: "long corridors and intersections with stubs"
start: [2.27, 3.03, 0.0]
goal: [2.27, 36.51]
moving_obstacles: []
