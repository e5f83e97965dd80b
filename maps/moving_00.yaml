# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_00"
description: "5 moving obstacles across the route"
start: [3.37, 6.01, 0.532]
goal: [34.15, 36.32]
moving_obstacles:
  - {"start": [20.12, 15.47], "end": [15.72, 25.21], "speed": 0.28, "radius": 0.34, "phase": 0.115}
  - {"start": [21.86, 16.33], "end": [13.07, 23.46], "speed": 0.35, "radius": 0.46, "phase": 0.34}
  - {"start": [19.78, 19.25], "end": [23.42, 28.68], "speed": 0.5, "radius": 0.46, "phase": 0.645}
  - {"start": [19.81, 18.7], "end": [22.88, 28.73], "speed": 0.49, "radius": 0.48, "phase": 0.797}
  - {"start": [10.0, 15.61], "end": [16.64, 16.0], "speed": 0.47, "radius": 0.45, "phase": 0.047}
