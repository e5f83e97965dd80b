"""Time of ``POST /plan`` on zig-zag mazes (issue 12, defect 2): answer or 503, in seconds.

Mazes of N x N cells at 0.05 m with a wall across every 4th row, open at alternate ends
(the raw path is about N^2 / 4 cells). Each map is sent inline in a fresh app (no cached
clearance tables). Prints N, the status, the wall time of the request and the point counts.

Run:  python benchmarks/plan_maze.py [--sizes 800 1200 2000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fastapi.testclient import TestClient

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from app.api import create_app  # noqa: E402
from tests.test_api_v2 import maze_body  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=[800, 1200, 2000])
    args = parser.parse_args()
    print("size  status  seconds  path_points  followed_points")
    for size in args.sizes:
        body = maze_body(size)
        with TestClient(create_app()) as client:
            began = time.perf_counter()
            response = client.post("/plan", json=body)
            seconds = time.perf_counter() - began
        got = response.json()
        print(f"{size:5d}  {response.status_code:6d}  {seconds:7.2f}  "
              f"{got.get('point_count', '-'):>11}  {got.get('followed_point_count', '-'):>15}")
        if response.status_code != 200:
            print("       ", got["errors"][0]["msg"][:120])


if __name__ == "__main__":
    main()
