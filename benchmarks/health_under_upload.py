"""``GET /health`` latency while large inline maps are posted (issue 12, defect 6).

Starts the API on uvicorn in a child process (or uses ``--url``), then runs ``--uploaders``
threads that each post ``--cells``-cell inline maps (12 MiB of JSON for 4,000,000 cells of
0 / 100, encoded beforehand) back to back, while one client times ``GET /health`` every
10 ms. ``--route maps`` posts them to ``POST /maps``; ``--route step`` posts them as the
inline ``map`` of a ``/step`` (with a two-point path, so the map's parse and its clearance
tables are the work). Prints the median and p95 of /health with and without the posts,
and their rate.

Target (issue 12): /health p95 under 20 ms while uploads run.

Run:  python benchmarks/health_under_upload.py [--route maps|step] [--cells 4000000]
          [--seconds 10] [--workers 1]
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from api_latency import start_server  # noqa: E402


def health_times(url: str, seconds: float) -> list[float]:
    times = []
    with httpx.Client(base_url=url, timeout=30) as client:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            began = time.perf_counter()
            client.get("/health")
            times.append(time.perf_counter() - began)
            time.sleep(0.01)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url")
    parser.add_argument("--cells", type=int, default=4_000_000)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--uploaders", type=int, default=1)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--route", choices=("maps", "step"), default="maps")
    args = parser.parse_args()
    process, url = (None, args.url) if args.url else start_server(args.workers)
    side = int(args.cells ** 0.5)
    stop = threading.Event()
    uploads = []
    statuses: dict[int, int] = {}

    # Encoded before the clock starts: json.dumps of a 4M-cell list holds this process's GIL
    # for about a second, which would stall the /health client here, not the server.
    rng = np.random.default_rng(0)
    maps = [{"occupancy": ((rng.random((side, side)) < 0.1) * 100).tolist(), "resolution": 0.05}
            for _ in range(3)]
    for spec in maps:  # a free square around (1, 1) for /step's state and path
        for row in spec["occupancy"][:40]:
            row[:40] = [0] * 40
    if args.route == "step":
        maps = [{"map": spec, "state": [1.0, 1.0, 0.0, 0.0, 0.0],
                 "goal": [1.5, 1.5], "path": [[1.0, 1.0], [1.5, 1.5]], "planner": "dwa"}
                for spec in maps]
    bodies = [json.dumps(body).encode() for body in maps]
    route = "/maps" if args.route == "maps" else "/step"

    def uploader(first: int) -> None:
        with httpx.Client(base_url=url, timeout=120) as client:
            while not stop.is_set():
                body = bodies[(first + len(uploads)) % len(bodies)]
                answer = client.post(route, content=body,
                                     headers={"content-type": "application/json"})
                statuses[answer.status_code] = statuses.get(answer.status_code, 0) + 1
                uploads.append(len(body))

    try:
        quiet = np.array(health_times(url, 2.0)) * 1e3
        threads = [threading.Thread(target=uploader, args=(k,)) for k in range(args.uploaders)]
        for thread in threads:
            thread.start()
        time.sleep(1.0)
        busy = np.array(health_times(url, args.seconds)) * 1e3
        stop.set()
        for thread in threads:
            thread.join()
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=10)
    size = uploads[0] / 2 ** 20 if uploads else 0
    print(f"GET /health, {args.workers if not args.url else '?'} worker(s): quiet median "
          f"{np.median(quiet):.2f} ms, p95 {np.percentile(quiet, 95):.2f} ms")
    print(f"  during {args.uploaders} back-to-back POST {route} of {side}x{side} maps "
          f"({size:.1f} MiB each, {len(uploads)} in {args.seconds + 1:g} s, statuses {statuses}): "
          f"median {np.median(busy):.2f} ms, p95 {np.percentile(busy, 95):.2f} ms, "
          f"max {busy.max():.1f} ms (target p95 < 20 ms)")


if __name__ == "__main__":
    main()
