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
start: [6.22, 7.95, 0.823]
goal: [30.05, 30.66]
moving_obstacles:
  - {"start": [24.29, 20.03], "end": [17.94, 24.26], "speed": 0.4, "radius": 0.47, "phase": 0.771}
  - {"start": [23.73, 19.31], "end": [15.76, 22.36], "speed": 0.47, "radius": 0.5, "phase": 0.681}
  - {"start": [16.01, 10.43], "end": [11.51, 19.84], "speed": 0.43, "radius": 0.44, "phase": 0.787}
  - {"start": [12.22, 14.5], "end": [18.92, 19.23], "speed": 0.54, "radius": 0.47, "phase": 0.375}
  - {"start": [21.06, 22.4], "end": [26.73, 27.18], "speed": 0.41, "radius": 0.49, "phase": 0.151}
