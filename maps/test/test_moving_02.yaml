# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_02"
description: "6 moving obstacles across the route"
start: [5.82, 8.14, 0.31]
goal: [30.44, 28.42]
moving_obstacles:
  - {"start": [15.56, 14.69], "end": [21.8, 22.78], "speed": 0.49, "radius": 0.5, "phase": 0.983}
  - {"start": [12.89, 17.04], "end": [23.13, 19.32], "speed": 0.4, "radius": 0.45, "phase": 0.201}
  - {"start": [20.3, 13.67], "end": [10.81, 18.64], "speed": 0.26, "radius": 0.32, "phase": 0.116}
  - {"start": [22.35, 14.37], "end": [17.02, 24.75], "speed": 0.32, "radius": 0.41, "phase": 0.712}
  - {"start": [13.47, 16.72], "end": [24.38, 21.14], "speed": 0.38, "radius": 0.41, "phase": 0.94}
  - {"start": [18.15, 14.21], "end": [11.06, 16.54], "speed": 0.4, "radius": 0.36, "phase": 0.052}
