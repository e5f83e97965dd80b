"""Episodes per second of `mcdwa tune`: a short study of mc-dwa on the first train maps, 1
seed, on the local process pool, with 1 and with N parallel trials (one batch of episodes
per N trials). Prints episodes/s, core utilisation (process CPU time / wall time / cores)
and the spread of episode times, which bounds what parallel trials gain on a big cluster.
Run: ``python benchmarks/tune_throughput.py [--maps 20] [--trials 4] [--parallel-trials 1,2]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from mcdwa import make_planner
from mcdwa.experiments import tune
from mcdwa.maps.bundled import bundled_maps


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the pool's workers), s."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--maps", type=int, default=20, help="train maps per trial")
    parser.add_argument("--trials", type=int, default=4, help="trials per study")
    parser.add_argument("--parallel-trials", default="1,2", help="comma list of N")
    parser.add_argument("--planner", default="mc-dwa")
    args = parser.parse_args()
    maps = list(bundled_maps("train").values())[:args.maps]
    cores = os.cpu_count() or 1
    print(f"load average before: {os.getloadavg()[0]:.2f} on {cores} cores")
    for parallel in (int(n) for n in args.parallel_trials.split(",")):
        with tempfile.TemporaryDirectory() as folder:
            request = tune.TuneRequest(
                planner=args.planner, maps=maps, seeds=(0,), trials=args.trials,
                objective=tune.Objective.parse("success,-TS"),
                space=tune.default_space(make_planner(args.planner)),
                out=Path(folder) / "study", parallel_trials=parallel)
            cpu, began = cpu_seconds(), time.perf_counter()
            study = tune.run_study(request)
            wall, used = time.perf_counter() - began, cpu_seconds() - cpu
        episodes = sum(t.user_attrs.get("episodes", 0) for t in study.trials)
        seconds = [t.user_attrs["seconds"] / max(t.user_attrs["episodes"], 1)
                   for t in study.trials if "seconds" in t.user_attrs]
        print(f"--parallel-trials {parallel}: {episodes} episodes in {wall:.1f} s = "
              f"{episodes / wall:.2f} episodes/s, core utilisation {used / wall / cores:.0%} "
              f"(load average {os.getloadavg()[0]:.2f}); trial time per episode: median "
              f"{statistics.median(seconds):.2f} s, max {max(seconds):.2f} s")


if __name__ == "__main__":
    main()
