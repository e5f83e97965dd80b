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
start: [5.86, 5.17, 0.815]
goal: [29.78, 28.56]
moving_obstacles:
  - {"start": [15.74, 12.0], "end": [19.31, 21.15], "speed": 0.26, "radius": 0.46, "phase": 0.478}
  - {"start": [16.06, 11.27], "end": [18.0, 20.91], "speed": 0.58, "radius": 0.31, "phase": 0.054}
  - {"start": [15.16, 8.88], "end": [10.22, 14.82], "speed": 0.21, "radius": 0.31, "phase": 0.474}
  - {"start": [24.99, 18.76], "end": [21.34, 25.42], "speed": 0.24, "radius": 0.32, "phase": 0.999}
