"""Median time of one MPPI cycle at Nav2's defaults, and where the time goes.

The ``mppi`` preset (Nav2's bringup: batch 2000, time_steps 56, model_dt 0.05, the
bringup critics) on a 40 m x 40 m map at 0.05 m/cell (800 x 800 cells, random boxes)
with an A* global path, the robot on the path at 0.3 m/s. The controller is warmed up
(numba compiled, warm start set) by a few executed cycles first; then the same cycle
(same state, same warm start, same noise) is timed ``--repeats`` times. Also batch 1000,
and the numpy backend. Target (issue 20): <= 12 ms with numba (Nav2's C++ figure,
11.79 ms at 2000 x 56, navigation2 PR #4352). Single-threaded: set
``NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1`` (the script does).
Run: ``python benchmarks/mppi_speed.py [--repeats 200]``.
"""

from __future__ import annotations

import argparse
import os

for _name in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from mcdwa import GridMap, make_planner  # noqa: E402
from mcdwa import backend as backend_module  # noqa: E402


def build_map(seed: int = 0) -> GridMap:
    rng = np.random.default_rng(seed)
    blocked = np.zeros((800, 800), dtype=bool)
    for _ in range(150):
        row, col = rng.integers(0, 780, 2)
        blocked[row:row + rng.integers(5, 20), col:col + rng.integers(5, 20)] = True
    blocked[380:420, :] = False  # a free lane through the middle
    blocked[:, 380:420] = False
    return GridMap.from_array(blocked, 0.05)


def measure(batch: int, backend: str, repeats: int, grid, path, goal
            ) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """Median and minimum ms of one cycle, and the median and minimum ms of each stage."""
    backend_module.use(backend)  # the clearance lookups and the MPPI kernels alike
    planner = make_planner("mppi", batch_size=batch)
    controller = planner.controller()
    state = np.array([*path[40], np.arctan2(*(path[41] - path[40])[::-1]), 0.3, 0.0])
    for _ in range(5):  # compile, and a warm start like a running robot's
        decision = controller.plan(state, grid, path, goal)
        controller.debrief(decision)
    times, stages = [], {}
    for _ in range(repeats):
        began = time.perf_counter()
        controller.plan(state, grid, path, goal)
        times.append(time.perf_counter() - began)
    for _ in range(max(5, repeats // 4)):  # the stages, timed apart (the laps cost a little)
        laps: dict[str, float] = {}
        controller.plan(state, grid, path, goal, timings=laps)
        for stage, seconds in laps.items():
            stages.setdefault(stage, []).append(seconds)
    return (float(np.median(times)) * 1e3, float(np.min(times)) * 1e3,
            {k: (float(np.median(v)) * 1e3, float(np.min(v)) * 1e3) for k, v in stages.items()})


compiled = "numba" in backend_module.available()

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    grid = build_map()
    start, goal = np.array([1.0, 20.0]), np.array([39.0, 20.5])
    path = make_planner("mppi").plan_path(grid, start, goal)
    load = os.getloadavg()[0]
    print(f"MPPI cycle, map 800x800 cells at 0.05 m, path {len(path)} points; "
          f"median of {args.repeats}; load average {load:.1f} on {os.cpu_count()} cores")
    backends = ["numba", "numpy"] if compiled else ["numpy"]
    for backend in backends:
        for batch in (2000, 1000):
            median, fastest, stages = measure(batch, backend, args.repeats, grid, path, goal)
            parts = ", ".join(f"{k} {a:.2f}/{b:.2f}" for k, (a, b) in stages.items())
            print(f"{backend:5s} batch {batch:4d} x 56: median {median:6.2f} ms, min "
                  f"{fastest:6.2f} ms; stages, median/min ms: {parts}")
