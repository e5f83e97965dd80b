"""Time and peak memory of building a map's clearance tables on big zig-zag mazes (issue 12).

The tables (``GridMap._tables``, the exact clearance model's per-cell candidate squares)
are built on a map's first clearance query: a 5 kB request (a 2000 x 2000 maze as a
base64 PNG) makes the server build them. Each size runs in a fresh child process, which
reports the build's wall time and its peak resident memory above the process's baseline
(Linux ``ru_maxrss``), so sizes do not share a heap. The maze is
tests/test_path_smoothing.zigzag_maze.

Run:  python benchmarks/clearance_tables.py [--sizes 1200 2000] [--wall-every 4]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.test_path_smoothing import zigzag_maze  # noqa: E402


def child(size: int, wall_every: int) -> None:
    from mcdwa.maps.grid import GridMap

    grid = GridMap(occupancy=zigzag_maze(size, wall_every), resolution=0.05)
    grid.blocked  # noqa: B018  (the map itself is not the tables' cost)
    base_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    began = time.perf_counter()
    tables = grid._tables()
    seconds = time.perf_counter() - began
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"size": size, "seconds": seconds, "peak_mib": peak_kib / 1024,
                      "base_mib": base_kib / 1024,
                      "tables_mib": sum(t.nbytes for t in tables) / 2 ** 20}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1200, 2000])
    parser.add_argument("--wall-every", type=int, default=4)
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.wall_every)
        return
    for size in args.sizes:
        out = subprocess.run([sys.executable, __file__, "--child", str(size), "--wall-every",
                              str(args.wall_every)], capture_output=True, text=True, check=True)
        row = json.loads(out.stdout)
        print(f"{size} x {size} zig-zag maze (walls every {args.wall_every} rows): tables in "
              f"{row['seconds']:.2f} s, peak RSS {row['peak_mib']:.0f} MiB "
              f"({row['peak_mib'] - row['base_mib']:.0f} MiB above the {row['base_mib']:.0f} "
              f"MiB before the build; the tables themselves {row['tables_mib']:.0f} MiB)")


if __name__ == "__main__":
    main()
