# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.
image: "test_moving_00.png"
mode: trinary
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: "test_moving_00"
description: "4 moving obstacles across the route"
start: [7.21, 7.75, 0.519]
goal: [28.92, 30.5]
moving_obstacles:
  - {"start": [24.0, 17.18], "end": [17.36, 26.55], "speed": 0.48, "radius": 0.36, "phase": 0.242}
  - {"start": [13.29, 13.68], "end": [17.78, 19.26], "speed": 0.33, "radius": 0.38, "phase": 0.29}
  - {"start": [19.0, 16.79], "end": [19.53, 23.97], "speed": 0.27, "radius": 0.38, "phase": 0.288}
  - {"start": [18.5, 19.92], "end": [24.2, 25.21], "speed": 0.4, "radius": 0.45, "phase": 0.82}
