# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "moving_07.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "moving_07"
description: "3 moving obstacles across the route"
start: [5.72, 7.77, 0.767]
goal: [29.29, 29.6]
moving_obstacles:
  - {"start": [15.08, 13.14], "end": [19.42, 23.75], "speed": 0.48, "radius": 0.37, "phase": 0.481}
  - {"start": [24.35, 19.39], "end": [12.6, 19.78], "speed": 0.37, "radius": 0.38, "phase": 0.346}
  - {"start": [19.75, 19.99], "end": [26.51, 27.81], "speed": 0.56, "radius": 0.4, "phase": 0.573}
