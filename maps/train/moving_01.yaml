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
start: [5.9, 8.64, 0.99]
goal: [29.42, 27.97]
moving_obstacles:
  - {"start": [17.69, 18.28], "end": [24.53, 23.99], "speed": 0.22, "radius": 0.46, "phase": 0.424}
  - {"start": [12.37, 17.61], "end": [23.11, 19.13], "speed": 0.29, "radius": 0.35, "phase": 0.245}
  - {"start": [22.33, 18.66], "end": [22.67, 25.9], "speed": 0.53, "radius": 0.36, "phase": 0.977}
  - {"start": [15.23, 15.53], "end": [21.62, 22.35], "speed": 0.31, "radius": 0.39, "phase": 0.275}
  - {"start": [10.91, 11.33], "end": [17.46, 19.57], "speed": 0.57, "radius": 0.35, "phase": 0.18}
