"""Episodes per second under the BARN protocol (mcdwa bench --protocol barn), per planner.

Runs every planner on BARN worlds (default: the first 6 validation worlds of
``../shared/fixtures/barn/worlds``, 1 run each) through the bench's own task
runner on the local executor, and prints, per planner, the episodes, the
simulated seconds, the wall time, episodes/s and simulated seconds per wall
second, the CPU seconds per episode (this process and its workers), plus the whole batch,
and the machine's load average before and after.
Under the protocol a cycle is 0.05 s (20 Hz) and an episode lasts up to 100 s of
simulated time (2000 cycles).

Sensing is on by default, as under ``--protocol barn``: BARN's laser (720 beams
over 270°) scans each cycle and the planner and navigator read the sensed costmap
(:mod:`mcdwa.sensing`). Each planner runs with its own navigator (``move-base``
for ``move-base-dwa``, re-planning at 20 Hz; ``none`` for the others) unless
``--navigator`` names one. Loading a world (SDF parse, rasterisation, the
clearance tables) is inside the timing.

Run: ``python benchmarks/barn_throughput.py [--worlds DIR] [--count 6] [--workers 2]
[--planners move-base-dwa] [--sensing on|off] [--navigator NAME]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from mcdwa.cli import find_maps
from mcdwa.experiments.barn import (
    BARN_ROBOT,
    barn_overrides,
    make_barn_tasks,
    run_barn_task,
    select_worlds,
)
from mcdwa.experiments.bench import build_planner, run_tasks

FIXTURES = Path(__file__).resolve().parents[1] / ".." / "shared" / "fixtures" / "barn" / "worlds"


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished workers, s (the pool's
    workers are joined before the figure is read; under load the wall time is not the
    machine's speed, the CPU time nearly is)."""
    times = os.times()
    return times.user + times.system + times.children_user + times.children_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", default=str(FIXTURES))
    parser.add_argument("--split", default="barn-val")
    parser.add_argument("--count", type=int, default=6, help="worlds (first N of the split)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--planners", default="move-base-dwa")
    parser.add_argument("--sensing", choices=("on", "off"), default="on")
    parser.add_argument("--navigator", default=None,
                        help="for every planner (default: each planner's own)")
    args = parser.parse_args()
    worlds = select_worlds(find_maps([args.worlds]), args.split)[:args.count]
    planners = args.planners.split(",")
    print(f"BARN protocol, {len(worlds)} worlds ({args.split}: "
          f"{', '.join(p.stem for p in worlds)}), 1 run, {args.workers} workers, "
          f"sensing {args.sensing}, navigator {args.navigator or 'own'}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start")
    total_episodes, total_sim, total_wall = 0, 0.0, 0.0
    for name in planners:
        tasks = make_barn_tasks(worlds, [name], 1, sensing=args.sensing,
                                navigator=args.navigator)
        began, cpu_began = time.perf_counter(), _cpu_seconds()
        result = run_tasks(tasks, workers=args.workers, runner=run_barn_task)
        wall, cpu = time.perf_counter() - began, _cpu_seconds() - cpu_began
        dt = build_planner(name, barn_overrides(), robot=BARN_ROBOT).params.dt
        simulated = sum((row["TS"] or 0) * dt for row in result.rows)
        episodes = len(result.rows)
        reasons: dict[str, int] = {}
        for row in result.rows:
            reasons[row["reason"]] = reasons.get(row["reason"], 0) + 1
        outcome = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))
        total_episodes, total_sim, total_wall = (total_episodes + episodes,
                                                 total_sim + simulated, total_wall + wall)
        print(f"{name:10s} {episodes:3d} episodes  {simulated:7.1f} s simulated  "
              f"{wall:6.1f} s wall  {episodes / wall:5.2f} episodes/s  "
              f"{simulated / wall:6.1f} sim-s/s  {cpu / max(episodes, 1):6.1f} CPU s/episode  "
              f"({outcome})")
    print(f"{'all':10s} {total_episodes:3d} episodes  {total_sim:7.1f} s simulated  "
          f"{total_wall:6.1f} s wall  {total_episodes / total_wall:5.2f} episodes/s  "
          f"{total_sim / total_wall:6.1f} sim-s/s  (load average {os.getloadavg()[0]:.1f} at "
          "the end)")


if __name__ == "__main__":
    main()
