"""Median time of one full Planner.step, K = 800 candidates x N = 20 steps.

Map: 40 m x 40 m at 0.05 m/cell (800 x 800 cells) with random boxes; a
straight global path and two moving obstacles. Prints one line per planner, then
the same for ``plain-numpy``: a self-contained vectorised DWA with six simple
terms (below), the yardstick the full cycle (every term for every candidate,
every constraint mask, the Decision) is measured against. With numba installed
(``pip install 'mcdwa[fast]'``) every planner is timed on both backends of
:mod:`mcdwa.backend` (numba, then numpy; same decisions), and the last lines give each
backend's mc-dwa median as a ratio of the yardstick's. A last, interleaved run alternates
one mc-dwa step and one yardstick step, so that a change of load on a shared machine
falls on both alike: it prints the medians of wall and of CPU (thread) time, and the
median of the per-pair ratios. Run:
``python benchmarks/step_speed.py [repeats]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from mcdwa import PLANNER_NAMES, GridMap, backend, make_planner


def build_map(seed: int = 0) -> GridMap:
    rng = np.random.default_rng(seed)
    blocked = np.zeros((800, 800), dtype=bool)
    for _ in range(150):
        row, col = rng.integers(0, 780, 2)
        blocked[row:row + rng.integers(5, 20), col:col + rng.integers(5, 20)] = True
    blocked[380:420, :] = False  # a free lane for the robot
    return GridMap.from_array(blocked, 0.05)


def plain_numpy_dwa(state, grid, path, goal, obstacles, *, v_samples=20, yaw_rate_samples=40,
                    steps=20, dt=0.1, radius=0.4):
    """A plain vectorised DWA: constant-velocity rollouts, the map's clearance lookup plus
    the obstacles, six terms (heading, clearance, velocity, path distance, goal distance,
    yaw-rate smoothness), min-max normalisation, argmax. Returns the [v, yaw_rate]."""
    v0, w0 = state[3], state[4]
    v = np.linspace(max(0.0, v0 - 0.04), min(2.0, v0 + 0.04), v_samples)
    w = np.linspace(w0 - 0.078, w0 + 0.078, yaw_rate_samples)
    v, w = (a.ravel() for a in np.meshgrid(v, w, indexing="ij"))  # (K,)
    t = np.arange(1, steps + 1) * dt
    yaw = state[2] + w[:, None] * t  # (K, N)
    heading = np.concatenate([np.full((len(v), 1), state[2]), yaw[:, :-1]], axis=1)
    x = state[0] + np.cumsum(v[:, None] * dt * np.cos(heading), axis=1)
    y = state[1] + np.cumsum(v[:, None] * dt * np.sin(heading), axis=1)
    clear = grid.clearance_at(np.stack([x, y], axis=-1))
    for ox, oy, _, _, r in obstacles:
        clear = np.minimum(clear, np.hypot(x - ox, y - oy) - r)
    clear = clear.min(axis=1) - radius
    to_goal = np.arctan2(goal[1] - y[:, -1], goal[0] - x[:, -1])
    terms = np.stack([
        np.pi - np.abs((yaw[:, -1] - to_goal + np.pi) % (2 * np.pi) - np.pi),
        np.minimum(clear, 2.0),
        v,
        -np.abs(y - path[0, 1]).max(axis=1),  # the straight path y = const
        -np.hypot(goal[0] - x[:, -1], goal[1] - y[:, -1]),
        -np.abs(w - w0),
    ])
    admissible = clear > 0
    low = np.where(admissible, terms, np.inf).min(axis=1, keepdims=True)
    high = np.where(admissible, terms, -np.inf).max(axis=1, keepdims=True)
    score = ((terms - low) / np.maximum(high - low, 1e-12)).T @ np.array(
        [2.0, 0.2, 0.2, 1.0, 1.0, 0.3])
    best = int(np.argmax(np.where(admissible, score, -np.inf)))
    return np.array([v[best], w[best]])


def median_ms(run, repeats: int) -> tuple[float, float]:
    """(median, p90) wall time of ``run()`` in ms, after a warm-up call (numba compiles)."""
    run()
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        run()
        times.append(time.perf_counter() - began)
    return 1e3 * np.median(times), 1e3 * np.percentile(times, 90)


def main(repeats: int = 300) -> None:
    grid = build_map()
    path = np.stack([np.linspace(2, 38, 361), np.full(361, 20.0)], axis=1)
    state = np.array([5.0, 20.0, 0.1, 1.0, 0.05])
    obstacles = np.array([[12.0, 21.0, -0.3, 0.0, 0.4], [15.0, 18.0, 0.0, 0.4, 0.4]])
    history = np.array([[0.96, 0.05]])
    backends = backend.available()
    if "numba" not in backends:
        print("numba is not installed (pip install 'mcdwa[fast]'): numpy only")
    mc_dwa = {}
    for name_of_backend in backends:
        with backend.use(name_of_backend):
            for name in PLANNER_NAMES:
                planner = make_planner(name, v_samples=20, yaw_rate_samples=40, horizon=2.0)
                decision = planner.step(state, grid, path, (38.0, 20.0), obstacles=obstacles,
                                        history=history)
                assert decision.rollouts.shape == (800, 21, 5)
                median, p90 = median_ms(lambda p=planner: p.step(
                    state, grid, path, (38.0, 20.0), obstacles=obstacles, history=history),
                    repeats)
                if name == "mc-dwa":
                    mc_dwa[name_of_backend] = median
                print(f"{name:14s} [{name_of_backend}] K=800 N=20: median {median:.3f} ms, "
                      f"p90 {p90:.3f} ms per step")
    with backend.use("numpy"):  # the reference is numpy throughout, its clearance lookup too
        median, p90 = median_ms(lambda: plain_numpy_dwa(state, grid, path, (38.0, 20.0),
                                                        obstacles), repeats)
    print(f"{'plain-numpy':14s} [numpy] K=800 N=20: median {median:.3f} ms, "
          f"p90 {p90:.3f} ms per step (6 terms, reference)")
    for name_of_backend, value in mc_dwa.items():
        print(f"mc-dwa [{name_of_backend}] / plain-numpy: {value / median:.2f}x")
    for name_of_backend in backends:
        print(interleaved(name_of_backend, state, grid, path, obstacles, history, repeats))


def interleaved(name_of_backend: str, state, grid, path, obstacles, history,
                repeats: int) -> str:
    """Alternate one mc-dwa step on ``name_of_backend`` and one yardstick step (numpy),
    ``repeats`` pairs; the line with both medians (wall and CPU ms) and the pair ratio."""
    with backend.use(name_of_backend):
        planner = make_planner("mc-dwa", v_samples=20, yaw_rate_samples=40, horizon=2.0)
    runs = {
        "mc-dwa": (name_of_backend, lambda: planner.step(
            state, grid, path, (38.0, 20.0), obstacles=obstacles, history=history)),
        "plain-numpy": ("numpy", lambda: plain_numpy_dwa(state, grid, path, (38.0, 20.0),
                                                         obstacles)),
    }
    wall = {name: [] for name in runs}
    cpu = {name: [] for name in runs}
    for pair in range(repeats + 1):  # pair 0 warms up
        for name, (use, run) in runs.items():
            with backend.use(use):
                began, began_cpu = time.perf_counter(), time.thread_time()
                run()
                ended, ended_cpu = time.perf_counter(), time.thread_time()
            if pair:
                wall[name].append(ended - began)
                cpu[name].append(ended_cpu - began_cpu)
    ratio = np.median(np.array(wall["mc-dwa"]) / np.array(wall["plain-numpy"]))
    return (f"interleaved, {repeats} pairs: mc-dwa [{name_of_backend}] wall "
            f"{1e3 * np.median(wall['mc-dwa']):.3f} ms, cpu {1e3 * np.median(cpu['mc-dwa']):.3f}"
            f" ms; plain-numpy wall {1e3 * np.median(wall['plain-numpy']):.3f} ms, cpu "
            f"{1e3 * np.median(cpu['plain-numpy']):.3f} ms; ratio of medians "
            f"{np.median(wall['mc-dwa']) / np.median(wall['plain-numpy']):.2f}x (cpu "
            f"{np.median(cpu['mc-dwa']) / np.median(cpu['plain-numpy']):.2f}x), "
            f"median pair ratio {ratio:.2f}x")

if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)
