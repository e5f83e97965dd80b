# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_04.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_04"
description: "6 moving obstacles across the route"
start: [6.19, 6.91, 1.108]
goal: [29.96, 29.01]
moving_obstacles:
  - {"start": [17.9, 12.32], "end": [18.64, 23.96], "speed": 0.3, "radius": 0.31, "phase": 0.774}
  - {"start": [20.63, 12.43], "end": [12.63, 20.8], "speed": 0.48, "radius": 0.33, "phase": 0.827}
  - {"start": [10.27, 7.91], "end": [14.31, 17.25], "speed": 0.52, "radius": 0.32, "phase": 0.286}
  - {"start": [20.47, 12.13], "end": [12.59, 20.91], "speed": 0.42, "radius": 0.37, "phase": 0.617}
  - {"start": [22.05, 15.55], "end": [16.94, 23.01], "speed": 0.45, "radius": 0.39, "phase": 0.613}
  - {"start": [17.72, 14.61], "end": [19.15, 21.98], "speed": 0.44, "radius": 0.38, "phase": 0.364}
