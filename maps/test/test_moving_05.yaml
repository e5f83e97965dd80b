# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_05.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_05"
description: "6 moving obstacles across the route"
start: [5.46, 6.44, 0.25]
goal: [30.61, 28.51]
moving_obstacles:
  - {"start": [15.93, 9.77], "end": [9.46, 15.81], "speed": 0.54, "radius": 0.41, "phase": 0.708}
  - {"start": [23.74, 16.78], "end": [22.11, 26.76], "speed": 0.36, "radius": 0.41, "phase": 0.27}
  - {"start": [18.33, 19.45], "end": [25.76, 22.54], "speed": 0.36, "radius": 0.46, "phase": 0.125}
  - {"start": [20.81, 21.22], "end": [26.42, 23.53], "speed": 0.35, "radius": 0.34, "phase": 0.548}
  - {"start": [10.22, 9.24], "end": [14.2, 15.49], "speed": 0.24, "radius": 0.48, "phase": 0.218}
  - {"start": [19.26, 13.44], "end": [13.83, 18.89], "speed": 0.27, "radius": 0.48, "phase": 0.414}
