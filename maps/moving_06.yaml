# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_06.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_06"
description: "4 moving obstacles across the route"
start: [3.54, 3.28, 1.034]
goal: [34.49, 36.64]
moving_obstacles:
  - {"start": [25.11, 19.45], "end": [17.09, 24.96], "speed": 0.4, "radius": 0.47, "phase": 0.077}
  - {"start": [15.95, 17.13], "end": [22.72, 23.48], "speed": 0.53, "radius": 0.35, "phase": 0.914}
  - {"start": [19.61, 19.74], "end": [23.19, 25.32], "speed": 0.28, "radius": 0.3, "phase": 0.003}
  - {"start": [27.69, 21.71], "end": [18.35, 26.84], "speed": 0.52, "radius": 0.4, "phase": 0.884}
