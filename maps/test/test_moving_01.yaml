# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_01.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_01"
description: "5 moving obstacles across the route"
start: [5.68, 6.23, 0.472]
goal: [30.62, 29.86]
moving_obstacles:
  - {"start": [16.08, 13.77], "end": [21.32, 23.37], "speed": 0.47, "radius": 0.37, "phase": 0.381}
  - {"start": [27.67, 19.52], "end": [18.86, 26.27], "speed": 0.27, "radius": 0.43, "phase": 0.749}
  - {"start": [24.47, 20.15], "end": [17.61, 21.41], "speed": 0.49, "radius": 0.41, "phase": 0.161}
  - {"start": [18.17, 11.98], "end": [8.18, 14.68], "speed": 0.45, "radius": 0.36, "phase": 0.653}
  - {"start": [19.51, 13.02], "end": [14.26, 20.67], "speed": 0.49, "radius": 0.41, "phase": 0.916}
