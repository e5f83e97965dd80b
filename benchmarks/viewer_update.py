"""Server-side time of one playground update at K = 800 candidates x N = 20 steps.

One update = ``Playground.step`` (advance robots and obstacles) + planning the
next cycle's preview + candidate colouring + every scene layer and panel
redrawn inside ``server.atomic()`` (no browser attached: this is the server's
share of a frame). Budget at 20 Hz: 50 ms.

Then the frozen-cycle re-score (issue 13): the viewer is frozen on a past cycle and a
weight is changed, as the slider does; timed are :func:`mcdwa.dwa.rescore.rescore`
alone, and the whole server-side reaction: ``Playground.set_param`` (which also
replans every robot's live preview) + the redraw of the frozen cycle re-scored
(colours, sensitivity, margins of a pinned candidate, figure, panels). Target: 20 ms.
The (v, ω) card in the scene (Window → show in the scene: the figure encoded a second
time, for the scene) is on unless ``--no-card``.
Run: ``python benchmarks/viewer_update.py [--cycles 200] [--map moving_00] [--planner mc-dwa]
[--no-card]``.
"""

from __future__ import annotations

import argparse
import socket
import time

import numpy as np

from app.viewer.colours import candidate_colors
from app.viewer.state import Playground
from app.viewer.viewer import Viewer
from mcdwa.dwa.rescore import rescore


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--map", default="moving_00")
    parser.add_argument("--planner", default="mc-dwa")
    parser.add_argument("--card", action=argparse.BooleanOptionalAction, default=True,
                        help="draw the (v, ω) card in the scene (default: on)")
    args = parser.parse_args()
    playground = Playground(args.map, args.planner, overrides={"v_samples": 20,
                                                               "yaw_rate_samples": 40})
    viewer = Viewer(playground, port=free_port(), threads=False)
    viewer.settings.window_in_scene = args.card
    params = playground.planner.params
    assert (params.candidates, params.steps) == (800, 20)
    step_ms, colour_ms, draw_ms, total_ms = [], [], [], []
    try:
        for _ in range(args.cycles):
            if playground.finished:
                playground.reset()
            began = time.perf_counter()
            playground.step()
            playground.decision  # noqa: B018 (the next cycle is planned lazily; count it here)
            stepped = time.perf_counter()
            if playground.decision is not None:  # None: the cycle just ended the episode
                candidate_colors(playground.decision, "total")
            coloured = time.perf_counter()
            viewer.draw()  # colours again, then every layer + panels
            drawn = time.perf_counter()
            step_ms.append(1e3 * (stepped - began))
            colour_ms.append(1e3 * (coloured - stepped))
            draw_ms.append(1e3 * (drawn - coloured))
            total_ms.append(1e3 * (drawn - began))
        rescore_ms, react_ms = [], []
        frozen = max(playground.first_kept_step, playground.steps - 10)
        record = playground.record(frozen)
        viewer.freeze(frozen)
        viewer.pin(int(np.flatnonzero(~record.decision.admissible)[0])
                   if (~record.decision.admissible).any() else 0)
        key = record.decision.term_keys[0]
        for i in range(args.cycles):
            weight = 0.5 + (i % 20) * 0.25
            began = time.perf_counter()
            rescore(record.decision, {key: weight})
            rescored = time.perf_counter()
            playground.set_param(key, weight)
            viewer.draw()
            drawn = time.perf_counter()
            assert viewer.settings.frozen_step == frozen
            rescore_ms.append(1e3 * (rescored - began))
            react_ms.append(1e3 * (drawn - rescored))
    finally:
        viewer.stop()
    for name, values in (("planner step", step_ms), ("colouring", colour_ms),
                         ("draw (colour + scene + panels)", draw_ms),
                         ("update total", total_ms), ("frozen: rescore()", rescore_ms),
                         ("frozen: weight change + redraw", react_ms)):
        print(f"{name:32s} median {np.median(values):7.2f} ms, "
              f"p95 {np.percentile(values, 95):7.2f} ms")
    verdict = "fits" if np.percentile(total_ms, 95) <= 50.0 else "exceeds"
    card = "with" if args.card else "without"
    print(f"K=800 N=20 on {args.map} ({args.planner}), {args.cycles} cycles, {card} the (v, ω) "
          f"card: p95 {verdict} the 50 ms budget of 20 Hz")
    verdict = "within" if np.percentile(react_ms, 95) <= 20.0 else "over"
    print(f"re-score of frozen cycle {frozen} after a weight change: p95 {verdict} the "
          f"20 ms target")


if __name__ == "__main__":
    main()
