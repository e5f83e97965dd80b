"""Wall time of a whole 500-step `simulate` episode on a 400 x 400 cell map (35 % obstacles).

The robot is boxed in a free pocket so the episode runs all 500 steps (no early goal);
prints the time of the episode and of A* on the same map. Run:
``python benchmarks/simulate_speed.py``.
"""

from __future__ import annotations

import time

import numpy as np

from mcdwa import GridMap, astar, make_planner, simulate


def main() -> None:
    rng = np.random.default_rng(0)
    blocked = rng.random((400, 400)) < 0.35
    blocked[:40, :40] = False  # start pocket
    blocked[-40:, -40:] = False  # goal pocket
    grid = GridMap.from_array(blocked, 0.1)
    start, goal = (2.0, 2.0, 0.8), (38.0, 38.0)
    for name in ("dwa", "mc-dwa"):
        planner = make_planner(name)
        began = time.perf_counter()
        episode = simulate(grid, start, goal, planner, max_steps=500,
                           path=np.array([start[:2], goal]), stuck_steps=10_000)
        elapsed = time.perf_counter() - began
        print(f"{name:7s} simulate: {len(episode.commands)} steps in {elapsed:.2f} s "
              f"({1e3 * elapsed / max(len(episode.commands), 1):.2f} ms/step, "
              f"end: {episode.reason})")
    times = []
    for _ in range(5):
        began = time.perf_counter()
        astar(grid, start[:2], goal, clearance=0.0)
        times.append(time.perf_counter() - began)
    print(f"A* (smoothed) on the same 400 x 400 map: median {1e3 * np.median(times):.1f} ms")


if __name__ == "__main__":
    main()
