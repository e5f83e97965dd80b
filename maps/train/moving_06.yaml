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
start: [5.54, 5.22, 1.049]
goal: [28.49, 30.71]
moving_obstacles:
  - {"start": [22.57, 16.93], "end": [14.55, 22.43], "speed": 0.4, "radius": 0.47, "phase": 0.077}
  - {"start": [13.87, 15.06], "end": [20.63, 21.4], "speed": 0.53, "radius": 0.35, "phase": 0.914}
  - {"start": [16.99, 17.14], "end": [20.58, 22.72], "speed": 0.28, "radius": 0.3, "phase": 0.003}
  - {"start": [24.65, 18.7], "end": [15.31, 23.83], "speed": 0.52, "radius": 0.4, "phase": 0.884}
