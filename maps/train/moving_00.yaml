# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_00"
description: "5 moving obstacles across the route"
start: [5.37, 7.41, 0.545]
goal: [28.15, 30.45]
moving_obstacles:
  - {"start": [18.34, 13.43], "end": [13.94, 23.17], "speed": 0.28, "radius": 0.34, "phase": 0.115}
  - {"start": [20.2, 14.4], "end": [11.41, 21.53], "speed": 0.35, "radius": 0.46, "phase": 0.34}
  - {"start": [17.04, 16.35], "end": [20.69, 25.77], "speed": 0.5, "radius": 0.46, "phase": 0.645}
  - {"start": [17.14, 15.86], "end": [20.21, 25.88], "speed": 0.49, "radius": 0.48, "phase": 0.797}
  - {"start": [9.41, 14.66], "end": [16.05, 15.05], "speed": 0.47, "radius": 0.45, "phase": 0.047}
