# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_07"
description: "3 moving obstacles across the route"
start: [3.72, 6.47, 0.76]
goal: [35.29, 35.25]
moving_obstacles:
  - {"start": [16.99, 15.24], "end": [21.33, 25.85], "speed": 0.48, "radius": 0.37, "phase": 0.481}
  - {"start": [26.68, 21.86], "end": [14.93, 22.24], "speed": 0.37, "radius": 0.38, "phase": 0.346}
  - {"start": [23.67, 23.82], "end": [30.42, 31.64], "speed": 0.56, "radius": 0.4, "phase": 0.573}
