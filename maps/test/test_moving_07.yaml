# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_07"
description: "6 moving obstacles across the route"
start: [7.75, 8.61, 0.737]
goal: [29.72, 27.33]
moving_obstacles:
  - {"start": [20.15, 13.87], "end": [13.38, 18.72], "speed": 0.31, "radius": 0.32, "phase": 0.503}
  - {"start": [23.25, 16.54], "end": [24.57, 28.22], "speed": 0.45, "radius": 0.36, "phase": 0.946}
  - {"start": [9.61, 12.29], "end": [17.2, 14.56], "speed": 0.45, "radius": 0.32, "phase": 0.131}
  - {"start": [17.99, 14.3], "end": [21.42, 23.29], "speed": 0.24, "radius": 0.43, "phase": 0.487}
  - {"start": [21.5, 14.98], "end": [20.41, 24.75], "speed": 0.38, "radius": 0.44, "phase": 0.514}
  - {"start": [16.61, 19.99], "end": [26.15, 20.46], "speed": 0.36, "radius": 0.38, "phase": 0.001}
