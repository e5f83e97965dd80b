# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_03"
description: "6 moving obstacles across the route"
start: [5.3, 5.34, 0.775]
goal: [28.19, 28.79]
moving_obstacles:
  - {"start": [15.64, 14.21], "end": [21.98, 24.15], "speed": 0.33, "radius": 0.39, "phase": 0.138}
  - {"start": [16.45, 9.43], "end": [12.54, 20.08], "speed": 0.21, "radius": 0.47, "phase": 0.404}
  - {"start": [18.15, 18.63], "end": [22.87, 23.22], "speed": 0.23, "radius": 0.3, "phase": 0.556}
  - {"start": [17.45, 12.67], "end": [13.01, 18.35], "speed": 0.44, "radius": 0.44, "phase": 0.452}
  - {"start": [6.53, 10.78], "end": [16.35, 12.48], "speed": 0.38, "radius": 0.37, "phase": 0.49}
  - {"start": [16.05, 18.51], "end": [23.04, 21.35], "speed": 0.35, "radius": 0.3, "phase": 0.354}
