# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_06.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_06"
description: "3 moving obstacles across the route"
start: [5.14, 5.83, 0.35]
goal: [30.43, 27.78]
moving_obstacles:
  - {"start": [15.86, 13.83], "end": [20.73, 20.67], "speed": 0.29, "radius": 0.46, "phase": 0.642}
  - {"start": [24.51, 16.48], "end": [19.31, 24.29], "speed": 0.31, "radius": 0.42, "phase": 0.698}
  - {"start": [18.01, 19.48], "end": [25.52, 21.03], "speed": 0.56, "radius": 0.35, "phase": 0.073}
