"""Timing of the global planner on a 400 x 400 random-obstacle grid.

Builds a 400 x 400 cell map at 0.1 m (40 m x 40 m) with ~35 % randomly blocked
cells (fixed seed; 1 m x 1 m squares at the start and goal corners cleared, and
the seed advanced until the corners are connected), then times
:func:`mcdwa.astar.astar` end to end (inflation, graph build, search, and
smoothing when enabled): the median of ``--repeats`` runs of the scipy
Dijkstra search, raw and smoothed, and a single run with the tests' pure-Python
A* reference (``tests/reference_astar.py``) as the search.

Run:  python benchmarks/astar_speed.py [--repeats 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from mcdwa.astar import NoPathError, astar, plan_path
from mcdwa.maps.grid import GridMap

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_astar import plan_path_astar  # noqa: E402 (the tests' reference search)

SIZE = 400  # cells per side
RESOLUTION = 0.1  # m / cell
DENSITY = 0.35  # fraction of blocked cells
CORNER = 10  # cleared corner squares, cells
START = (0.5, 0.5)  # m
GOAL = (SIZE * RESOLUTION - 0.5, SIZE * RESOLUTION - 0.5)  # m


def build_map(seed: int) -> tuple[GridMap, int]:
    """Random map whose start and goal corners are connected; returns (map, seed used)."""
    for attempt in range(seed, seed + 100):
        rng = np.random.default_rng(attempt)
        occupancy = rng.random((SIZE, SIZE)) < DENSITY
        occupancy[:CORNER, :CORNER] = False
        occupancy[-CORNER:, -CORNER:] = False
        grid = GridMap.from_array(occupancy, RESOLUTION, name=f"random-{attempt}")
        try:
            plan_path(grid, START, GOAL, smooth=False)
        except NoPathError:
            continue
        return grid, attempt
    raise RuntimeError("no connected random map found")


def median_ms(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        function()
        times.append(time.perf_counter() - begin)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    grid, seed = build_map(args.seed)
    blocked = grid.blocked.mean()
    raw = plan_path(grid, START, GOAL, smooth=False)
    smooth = plan_path(grid, START, GOAL)
    print(f"map: {SIZE} x {SIZE} cells at {RESOLUTION} m, seed {seed}, "
          f"{100 * blocked:.1f} % blocked; start {START} -> goal {GOAL}")
    print(f"path: octile cost {raw.cost_m:.3f} m, raw {len(raw.points)} points "
          f"{raw.length_m:.3f} m; smoothed {len(smooth.points)} points {smooth.length_m:.3f} m")

    rows = [
        ("dijkstra (scipy), raw", args.repeats,
         lambda: astar(grid, START, GOAL, smooth=False)),
        ("dijkstra (scipy), smoothed", args.repeats,
         lambda: astar(grid, START, GOAL)),
        ("astar (pure python), raw", 1,
         lambda: plan_path_astar(grid, START, GOAL, smooth=False)),
        ("astar (pure python), smoothed", 1,
         lambda: plan_path_astar(grid, START, GOAL)),
    ]
    astar(grid, START, GOAL)  # warm-up (imports, caches)
    for label, repeats, function in rows:
        statistic = "median of" if repeats > 1 else "single run,"
        print(f"{label:32s} {median_ms(function, repeats):8.1f} ms  ({statistic} {repeats})")
    check = plan_path_astar(grid, START, GOAL, smooth=False)
    print(f"backends agree on cost: {abs(check.cost_m - raw.cost_m) < 1e-9} "
          f"({check.cost_m:.6f} m vs {raw.cost_m:.6f} m)")


if __name__ == "__main__":
    main()
