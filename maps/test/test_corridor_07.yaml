# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_corridor_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_corridor_07"
description: "long corridors and intersections with stubs"
start: [2.24, 3.78, 0.0]
goal: [6.0, 30.0]
moving_obstacles: []
