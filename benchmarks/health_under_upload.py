"""``GET /health`` latency while large inline maps are posted (issue 12, defect 6).

Starts the API on uvicorn in a child process (or uses ``--url``), then runs ``--uploaders``
threads that each post ``--cells``-cell inline maps (12 MiB of JSON for 4,000,000 cells of
0 / 100, encoded beforehand) back to back, while one client times ``GET /health`` every
10 ms. ``--route maps`` posts them to ``POST /maps``; ``--route step`` posts them as the
inline ``map`` of a ``/step`` (with a two-point path, so the map's parse and its clearance
tables are the work). Prints the median and p95 of /health with and without the posts,
and their rate.

Target (issue 12): /health p95 under 20 ms while uploads run.

``--route yaml --probe step --uploaders 4`` is issue 22's case: four clients upload 250 kB
Nav2 map YAMLs back to back (read in the parse process within its time limit) while the
api_latency ``/step`` is timed; target: its median within 2x of the quiet one.

Run:  python benchmarks/health_under_upload.py [--route maps|step|yaml] [--cells 4000000]
          [--seconds 10] [--workers 1] [--probe health|step] [--yaml-kb 250]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from api_latency import start_server  # noqa: E402

STEP = {"map_id": "moving_00", "planner": "mc-dwa",
        "params": {"v_samples": 20, "yaw_rate_samples": 40, "horizon": 2.0, "dt": 0.1}}


def health_times(url: str, seconds: float, probe: str = "health") -> list[float]:
    """Times of ``GET /health`` (or, ``probe="step"``, of the api_latency ``/step``: the
    map's start, its path sent) every 10 ms for ``seconds``."""
    times = []
    with httpx.Client(base_url=url, timeout=60) as client:
        body = None
        if probe == "step":
            info = client.get("/maps/moving_00").json()
            path = client.post("/plan", json={"map_id": "moving_00"}).json()["path"]
            body = {**STEP, "state": [*info["start"], 0.0, 0.0], "goal": info["goal"],
                    "path": path}
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            began = time.perf_counter()
            if body is None:
                client.get("/health")
            else:
                client.post("/step", json=body)
            times.append(time.perf_counter() - began)
            time.sleep(0.01)
    return times


def yaml_upload(kilobytes: int) -> dict:
    """A Nav2 map upload whose YAML is ``kilobytes`` long (a list of zeros under an extra
    key: map_server ignores unknown keys, the parser still reads them) and a 20 x 20 PGM."""
    head = ("resolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
            "free_thresh: 0.196\njunk: [")
    count = max((kilobytes * 1000 - len(head)) // 2, 1)
    text = head + ",".join(["0"] * count) + "]\n"
    image = b"P5\n20 20\n255\n" + bytes([254]) * 400
    return {"yaml": ("junk.yaml", text.encode(), "application/yaml"),
            "image": ("junk.pgm", image, "image/x-portable-graymap")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url")
    parser.add_argument("--cells", type=int, default=4_000_000)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--uploaders", type=int, default=1)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--route", choices=("maps", "step", "yaml"), default="maps",
                        help="yaml: Nav2 uploads of --yaml-kb YAML each (issue 22)")
    parser.add_argument("--yaml-kb", type=int, default=250)
    parser.add_argument("--probe", choices=("health", "step"), default="health",
                        help="what is timed meanwhile: GET /health or the api_latency /step")
    args = parser.parse_args()
    process, url = (None, args.url) if args.url else start_server(args.workers)
    side = int(args.cells ** 0.5)
    stop = threading.Event()
    uploads = []
    statuses: dict[int, int] = {}

    # Encoded before the clock starts: json.dumps of a 4M-cell list holds this process's GIL
    # for about a second, which would stall the /health client here, not the server.
    rng = np.random.default_rng(0)
    if args.route == "yaml":
        side = 0
    maps = [] if args.route == "yaml" else [
        {"occupancy": ((rng.random((side, side)) < 0.1) * 100).tolist(), "resolution": 0.05}
        for _ in range(3)]
    for spec in maps:  # a free square around (1, 1) for /step's state and path
        for row in spec["occupancy"][:40]:
            row[:40] = [0] * 40
    if args.route == "step":
        maps = [{"map": spec, "state": [1.0, 1.0, 0.0, 0.0, 0.0],
                 "goal": [1.5, 1.5], "path": [[1.0, 1.0], [1.5, 1.5]], "planner": "dwa"}
                for spec in maps]
    bodies = [json.dumps(body).encode() for body in maps]
    route = "/step" if args.route == "step" else "/maps"
    upload = yaml_upload(args.yaml_kb) if args.route == "yaml" else None

    def uploader(first: int) -> None:
        with httpx.Client(base_url=url, timeout=120) as client:
            while not stop.is_set():
                if upload is not None:
                    answer = client.post(route, files=upload)
                    size = len(upload["yaml"][1])
                else:
                    body = bodies[(first + len(uploads)) % len(bodies)]
                    answer = client.post(route, content=body,
                                         headers={"content-type": "application/json"})
                    size = len(body)
                statuses[answer.status_code] = statuses.get(answer.status_code, 0) + 1
                uploads.append(size)

    try:
        load_before = os.getloadavg()[0]
        quiet = np.array(health_times(url, 3.0, args.probe)) * 1e3
        threads = [threading.Thread(target=uploader, args=(k,)) for k in range(args.uploaders)]
        for thread in threads:
            thread.start()
        time.sleep(1.0)
        busy = np.array(health_times(url, args.seconds, args.probe)) * 1e3
        stop.set()
        for thread in threads:
            thread.join()
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=10)
    size = uploads[0] / 2 ** 20 if uploads else 0
    what = "GET /health" if args.probe == "health" else "POST /step (moving_00, path sent)"
    kind = (f"{args.yaml_kb} kB Nav2 YAML uploads" if args.route == "yaml"
            else f"{side}x{side} maps")
    print(f"{what}, {args.workers if not args.url else '?'} worker(s): quiet median "
          f"{np.median(quiet):.2f} ms, p95 {np.percentile(quiet, 95):.2f} ms")
    print(f"  during {args.uploaders} back-to-back POST {route} of {kind} "
          f"({size:.2f} MiB each, {len(uploads)} in {args.seconds + 1:g} s, statuses {statuses}): "
          f"median {np.median(busy):.2f} ms ({np.median(busy) / np.median(quiet):.2f}x quiet), "
          f"p95 {np.percentile(busy, 95):.2f} ms, max {busy.max():.1f} ms")
    print(f"  load average (1 min) before / after: {load_before:.2f} / {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
