"""Server-side time of one playground update at K = 800 candidates x N = 20 steps.

One update = ``Playground.step`` (plan + advance robot and obstacles + plan the
next cycle's preview) + candidate colouring + every scene layer and panel
redrawn inside ``server.atomic()`` (no browser attached: this is the server's
share of a frame). Budget at 20 Hz: 50 ms. Run:
``python benchmarks/viewer_update.py [--cycles 200] [--map moving_00] [--planner mc-dwa]``.
"""

from __future__ import annotations

import argparse
import socket
import time

import numpy as np

from app.viewer.colours import candidate_colors
from app.viewer.state import Playground
from app.viewer.viewer import Viewer


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--map", default="moving_00")
    parser.add_argument("--planner", default="mc-dwa")
    args = parser.parse_args()
    playground = Playground(args.map, args.planner, overrides={"v_samples": 20,
                                                               "yaw_rate_samples": 40})
    viewer = Viewer(playground, port=free_port(), threads=False)
    params = playground.planner.params
    assert (params.candidates, params.steps) == (800, 20)
    step_ms, colour_ms, draw_ms, total_ms = [], [], [], []
    try:
        for _ in range(args.cycles):
            if playground.finished:
                playground.reset()
            began = time.perf_counter()
            playground.step()
            stepped = time.perf_counter()
            candidate_colors(playground.decision, "total")
            coloured = time.perf_counter()
            viewer.draw()  # colours again, then every layer + panels
            drawn = time.perf_counter()
            step_ms.append(1e3 * (stepped - began))
            colour_ms.append(1e3 * (coloured - stepped))
            draw_ms.append(1e3 * (drawn - coloured))
            total_ms.append(1e3 * (drawn - began))
    finally:
        viewer.stop()
    for name, values in (("planner step", step_ms), ("colouring", colour_ms),
                         ("draw (colour + scene + panels)", draw_ms),
                         ("update total", total_ms)):
        print(f"{name:32s} median {np.median(values):7.2f} ms, "
              f"p95 {np.percentile(values, 95):7.2f} ms")
    verdict = "fits" if np.percentile(total_ms, 95) <= 50.0 else "exceeds"
    print(f"K=800 N=20 on {args.map} ({args.planner}), {args.cycles} cycles: p95 {verdict} "
          f"the 50 ms budget of 20 Hz")


if __name__ == "__main__":
    main()
