"""Wall time of the full default benchmark: the 50 bundled maps x 5 planners, one seed.

Runs exactly what ``mcdwa bench --out bench-full`` runs (local process pool,
``os.cpu_count()`` workers), prints the wall time, where the time went
(planning vs. the rest of the episode loop, per planner) and the aggregate
table. Target: <= 120 s on a 2-core machine. The CPU time (this process and
its workers) is printed too: on a busy machine it, divided by the workers,
estimates the wall time on idle cores. Run:
``python benchmarks/bench_full.py [--workers N] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import os
import resource

import numpy as np

from mcdwa.cli import find_maps
from mcdwa.dwa.planners import BENCH_PLANNERS as PLANNER_NAMES
from mcdwa.experiments.aggregate import aggregate
from mcdwa.experiments.bench import make_tasks, run_tasks
from mcdwa.experiments.output import summary_markdown, write_outputs
from mcdwa.maps.bundled import bundled_maps_dir


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children, s."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                         resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", default="bench-full")
    args = parser.parse_args()

    maps = find_maps([str(bundled_maps_dir())])
    tasks = make_tasks(maps, PLANNER_NAMES, (0,), max_steps=500)
    cpu_began = _cpu_seconds()
    result = run_tasks(tasks, workers=args.workers)
    cpu = _cpu_seconds() - cpu_began
    write_outputs(result, args.out, PLANNER_NAMES,
                  settings={"command": "python benchmarks/bench_full.py"})
    rows = result.rows
    print(f"{len(rows)} episodes ({len(maps)} maps x {len(PLANNER_NAMES)} planners, seed 0) "
          f"on {args.workers} workers: wall time {result.wall_time:.1f} s (target 120 s)")
    print(f"CPU time of this process and its workers: {cpu:.1f} s -> {cpu / args.workers:.1f} s "
          f"wall on {args.workers} idle cores (load average now: "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())})")
    print("\nplanning time per planner (sum over episodes of planning_ms x TS):")
    total_planning = 0.0
    for name in PLANNER_NAMES:
        own = [r for r in rows if r["planner"] == name and r["TS"] is not None]
        steps = sum(r["TS"] for r in own)
        planning = sum(r["planning_ms"] * r["TS"] for r in own) / 1e3
        total_planning += planning
        print(f"  {name:9s} {steps:6d} steps, {planning:6.1f} s planning, "
              f"{1e3 * planning / max(steps, 1):.2f} ms/step, "
              f"mean TS {np.mean([r['TS'] for r in own]):.0f}")
    print(f"  all       {total_planning:.1f} s planning of {args.workers * result.wall_time:.1f} "
          "worker-seconds available (the rest: map loading, A*, simulator loop, pickling)")
    print()
    print(summary_markdown(aggregate(rows, PLANNER_NAMES), paper=True))


if __name__ == "__main__":
    main()
