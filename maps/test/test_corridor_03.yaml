# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_corridor_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_corridor_03"
description: "long corridors and intersections with stubs"
start: [2.39, 3.62, 0.0]
goal: [15.0, 24.0]
moving_obstacles: []
