# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_02.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_02"
description: "3 moving obstacles across the route"
start: [4.73, 4.98, 0.684]
goal: [34.02, 36.34]
moving_obstacles:
  - {"start": [23.02, 18.56], "end": [19.21, 26.47], "speed": 0.57, "radius": 0.5, "phase": 0.537}
  - {"start": [20.57, 16.86], "end": [12.76, 18.66], "speed": 0.6, "radius": 0.33, "phase": 0.693}
  - {"start": [16.71, 13.81], "end": [10.38, 15.03], "speed": 0.43, "radius": 0.37, "phase": 0.221}
