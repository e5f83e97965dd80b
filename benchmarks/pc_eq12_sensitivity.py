"""PC and PC_eq12 on the bundled suite, and PC_eq12's sensitivity to ε and to resampling.

Runs the bench (seed 0, 500 steps, the train split) with the five Table II
presets as shipped and dwa-fox. It prints the mean of the length-weighted PC,
PC_eq12 as the benchmark reports it (ε = 1e-4 m², one point per control
cycle), PC_eq12 with other ε, and PC_eq12 on the path resampled at equal arc
length, over: the episodes all five Table II presets solved ("common"), the
episodes dwa and mc-dwa both solved ("dwa+mc"), each planner's own successes
("own") and every simulated episode, failures included ("all").

Run: ``python benchmarks/pc_eq12_sensitivity.py [--maps DIR] [--workers N]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from mcdwa.cli import find_maps
from mcdwa.experiments.aggregate import case_key, common_successes
from mcdwa.experiments.bench import make_tasks, run_tasks
from mcdwa.experiments.metrics import path_curvature, path_curvature_eq12
from mcdwa.maps.bundled import split_dir

EPSILONS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2)  # m²
SPACINGS = (0.02, 0.05, 0.1, 0.2)  # m
TABLE_II = ("dwa", "e-dwa", "fuzzy-dwa", "pred-dwa", "mc-dwa")
PLANNERS = (*TABLE_II, "dwa-fox")
HEADER = ("PC", *(f"eq12 eps={eps:g}" for eps in EPSILONS),
          *(f"eq12 ds={ds:g}" for ds in SPACINGS))


def columns(positions: np.ndarray) -> list[float]:
    """The values of :data:`HEADER` for one executed path."""
    return [path_curvature(positions),
            *(path_curvature_eq12(positions, eps=eps) for eps in EPSILONS),
            *(path_curvature_eq12(positions, spacing=ds) for ds in SPACINGS)]


def report(map_paths: list, workers: int | None) -> None:
    tasks = make_tasks(map_paths, PLANNERS, (0,), keep_trajectories=True)
    result = run_tasks(tasks, workers=workers)
    by_case = {(t.planner, t.map_path, t.pair, t.seed): t for t in result.trajectories}
    scopes = {"common": common_successes(result.rows, TABLE_II),
              "dwa+mc": common_successes(result.rows, ("dwa", "mc-dwa")),
              "own": None, "all": None}
    print(f"{len(result.rows)} episodes in {result.wall_time:.0f} s\n")
    print("episodes | planner | n | " + " | ".join(HEADER))
    members = {"common": TABLE_II, "dwa+mc": ("dwa", "mc-dwa"), "own": PLANNERS,
               "all": PLANNERS}
    for scope, cases in scopes.items():
        for name in members[scope]:
            rows = [r for r in result.rows if r["planner"] == name and r["TS"] is not None
                    and (scope == "all" or r["reason"] == "goal")
                    and (cases is None or case_key(r) in cases)]
            values = [columns(by_case[(name, r["map_path"], r["pair"], r["seed"])].positions)
                      for r in rows]
            means = np.mean(values, axis=0) if values else []
            print(f"{scope} | {name} | {len(rows)} | " + " | ".join(f"{m:.3f}" for m in means))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default=str(split_dir("train")),
                        help="map folder (default: the train split)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    report(find_maps([args.maps]), args.workers)


if __name__ == "__main__":
    main()
