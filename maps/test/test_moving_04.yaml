# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_04"
description: "3 moving obstacles across the route"
start: [6.55, 5.18, 0.476]
goal: [28.91, 27.11]
moving_obstacles:
  - {"start": [12.29, 13.17], "end": [20.39, 16.4], "speed": 0.55, "radius": 0.47, "phase": 0.192}
  - {"start": [19.66, 12.11], "end": [8.83, 13.34], "speed": 0.6, "radius": 0.3, "phase": 0.088}
  - {"start": [15.66, 15.82], "end": [23.88, 20.47], "speed": 0.45, "radius": 0.32, "phase": 0.43}
