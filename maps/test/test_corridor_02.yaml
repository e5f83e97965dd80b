# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_corridor_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_corridor_02"
description: "long corridors and intersections with stubs"
start: [3.37, 2.53, 0.0]
goal: [24.0, 15.0]
moving_obstacles: []
