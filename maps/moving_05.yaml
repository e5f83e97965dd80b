# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_05"
description: "4 moving obstacles across the route"
start: [3.86, 3.22, 0.807]
goal: [35.78, 33.95]
moving_obstacles:
  - {"start": [17.64, 13.63], "end": [21.21, 22.78], "speed": 0.26, "radius": 0.46, "phase": 0.478}
  - {"start": [17.79, 12.74], "end": [19.73, 22.39], "speed": 0.58, "radius": 0.31, "phase": 0.054}
  - {"start": [15.44, 9.02], "end": [10.5, 14.96], "speed": 0.21, "radius": 0.31, "phase": 0.474}
  - {"start": [28.78, 22.12], "end": [25.12, 28.77], "speed": 0.24, "radius": 0.32, "phase": 0.999}
