"""Median time of one full Planner.step, K = 800 candidates x N = 20 steps.

Map: 40 m x 40 m at 0.05 m/cell (800 x 800 cells) with random boxes; a
straight global path. Prints one line per planner. Run:
``python benchmarks/step_speed.py``.
"""

from __future__ import annotations

import time

import numpy as np

from mcdwa import PLANNER_NAMES, GridMap, make_planner


def build_map(seed: int = 0) -> GridMap:
    rng = np.random.default_rng(seed)
    blocked = np.zeros((800, 800), dtype=bool)
    for _ in range(150):
        row, col = rng.integers(0, 780, 2)
        blocked[row:row + rng.integers(5, 20), col:col + rng.integers(5, 20)] = True
    blocked[380:420, :] = False  # a free lane for the robot
    return GridMap.from_array(blocked, 0.05)


def main(repeats: int = 300) -> None:
    grid = build_map()
    path = np.stack([np.linspace(2, 38, 361), np.full(361, 20.0)], axis=1)
    state = np.array([5.0, 20.0, 0.1, 1.0, 0.05])
    obstacles = np.array([[12.0, 21.0, -0.3, 0.0, 0.4], [15.0, 18.0, 0.0, 0.4, 0.4]])
    history = np.array([[0.96, 0.05]])
    for name in PLANNER_NAMES:
        planner = make_planner(name, v_samples=20, yaw_rate_samples=40)
        times = []
        for _ in range(repeats):
            began = time.perf_counter()
            decision = planner.step(state, grid, path, (38.0, 20.0), obstacles=obstacles,
                                    history=history)
            times.append(time.perf_counter() - began)
        assert decision.rollouts.shape == (800, 21, 5)
        print(f"{name:10s} K=800 N=20: median {1e3 * np.median(times):.3f} ms, "
              f"p90 {1e3 * np.percentile(times, 90):.3f} ms per step")


if __name__ == "__main__":
    main()
