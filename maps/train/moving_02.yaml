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
start: [6.73, 6.58, 0.707]
goal: [28.02, 30.47]
moving_obstacles:
  - {"start": [20.54, 15.99], "end": [16.73, 23.9], "speed": 0.57, "radius": 0.5, "phase": 0.537}
  - {"start": [19.31, 15.42], "end": [11.5, 17.21], "speed": 0.6, "radius": 0.33, "phase": 0.693}
  - {"start": [16.31, 13.16], "end": [9.97, 14.38], "speed": 0.43, "radius": 0.37, "phase": 0.221}
