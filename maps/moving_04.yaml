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
start: [4.19, 5.39, 1.101]
goal: [35.96, 34.51]
moving_obstacles:
  - {"start": [19.97, 14.37], "end": [20.71, 26.01], "speed": 0.3, "radius": 0.31, "phase": 0.774}
  - {"start": [22.14, 13.99], "end": [14.14, 22.36], "speed": 0.48, "radius": 0.33, "phase": 0.827}
  - {"start": [10.32, 8.19], "end": [14.36, 17.53], "speed": 0.52, "radius": 0.32, "phase": 0.286}
  - {"start": [21.95, 13.66], "end": [14.07, 22.45], "speed": 0.42, "radius": 0.37, "phase": 0.617}
  - {"start": [24.53, 17.96], "end": [19.42, 25.42], "speed": 0.45, "radius": 0.39, "phase": 0.613}
  - {"start": [19.84, 16.71], "end": [21.27, 24.08], "speed": 0.44, "radius": 0.38, "phase": 0.364}
