# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_01"
description: "5 moving obstacles across the route"
start: [3.9, 7.55, 0.986]
goal: [35.42, 33.21]
moving_obstacles:
  - {"start": [20.86, 21.29], "end": [27.7, 27.0], "speed": 0.22, "radius": 0.46, "phase": 0.424}
  - {"start": [14.39, 19.7], "end": [25.14, 21.23], "speed": 0.29, "radius": 0.35, "phase": 0.245}
  - {"start": [25.98, 22.04], "end": [26.32, 29.28], "speed": 0.53, "radius": 0.36, "phase": 0.977}
  - {"start": [17.49, 17.81], "end": [23.89, 24.63], "speed": 0.31, "radius": 0.39, "phase": 0.275}
  - {"start": [11.72, 12.47], "end": [18.28, 20.71], "speed": 0.57, "radius": 0.35, "phase": 0.18}
