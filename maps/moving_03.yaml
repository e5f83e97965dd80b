# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_03.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_03"
description: "5 moving obstacles across the route"
start: [4.22, 6.69, 0.816]
goal: [36.05, 36.57]
moving_obstacles:
  - {"start": [27.29, 23.25], "end": [20.95, 27.48], "speed": 0.4, "radius": 0.47, "phase": 0.771}
  - {"start": [26.27, 22.12], "end": [18.29, 25.17], "speed": 0.47, "radius": 0.5, "phase": 0.681}
  - {"start": [16.54, 11.44], "end": [12.04, 20.85], "speed": 0.43, "radius": 0.44, "phase": 0.787}
  - {"start": [13.36, 16.06], "end": [20.06, 20.78], "speed": 0.54, "radius": 0.47, "phase": 0.375}
  - {"start": [24.99, 26.46], "end": [30.66, 31.23], "speed": 0.41, "radius": 0.49, "phase": 0.151}
