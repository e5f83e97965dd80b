"""Episodes per second of one `mcdwa tune` trial batch: mc-dwa on the train split, 1 seed,
on the local process pool (the bench executor a trial runs on). Tuning time is trials x
maps x seeds / this figure. Run: ``python benchmarks/tune_throughput.py [--maps N]``.
"""

from __future__ import annotations

import argparse
import os
import time

from mcdwa import make_planner
from mcdwa.experiments import tune
from mcdwa.experiments.aggregate import aggregate
from mcdwa.maps.bundled import bundled_maps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--maps", type=int, default=50, help="train maps per trial")
    parser.add_argument("--planner", default="mc-dwa")
    args = parser.parse_args()
    maps = list(bundled_maps("train").values())[:args.maps]
    request = tune.TuneRequest(
        planner=args.planner, maps=maps, seeds=(0,), trials=1,
        objective=tune.Objective.parse("success,-TS"),
        space=tune.default_space(make_planner(args.planner)), out=None)
    began = time.perf_counter()
    rows = tune.evaluate_planner(args.planner, {}, request)
    wall = time.perf_counter() - began
    summary = aggregate(rows, [args.planner])[args.planner]
    rate = len(maps) / wall
    print(f"{args.planner}: one trial = {len(maps)} episodes in {wall:.1f} s on "
          f"{os.cpu_count()} cores: {rate:.2f} episodes/s (success "
          f"{summary['success_rate']:.2f})")
    print(f"a 200-trial, {len(maps)}-map, 1-seed study: about {200 * len(maps) / rate / 60:.0f} "
          "min")


if __name__ == "__main__":
    main()
