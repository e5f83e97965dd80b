"""One world (:mod:`mcdwa.world`): the planner, the simulator's contact check and the MSD
metric measure moving discs with the same function, to the bit; the first-period bound."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import mcdwa
from mcdwa.dwa.evaluate import edge_clearance, first_period_clearance
from mcdwa.dwa.params import Params
from mcdwa.dwa.window import rollout
from mcdwa.experiments.metrics import min_edge_clearance
from mcdwa.experiments.stepper import _first_contact
from mcdwa.maps.grid import GridMap
from mcdwa.world import World

PACKAGE = Path(mcdwa.__file__).parent


def scene(seed: int):
    rng = np.random.default_rng(seed)
    grid = GridMap.from_array(rng.random((60, 60)) < 0.05, 0.1)
    discs = np.column_stack([rng.uniform(1.0, 5.0, (3, 2)), rng.normal(size=(3, 2)),
                             rng.uniform(0.1, 0.4, 3)])
    return rng, grid, discs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planner_simulator_and_metric_read_the_same_disc_distance(each_backend, seed):
    rng, grid, discs = scene(seed)
    params = Params().replace(predict_obstacles=True)
    state = np.array([3.0, 3.0, rng.uniform(-3, 3), 0.5, 0.2])
    rollouts = rollout(state, np.column_stack([rng.uniform(0, 1, 40), rng.uniform(-1, 1, 40)]),
                       dt=params.dt, steps=params.steps)
    world = World(grid, discs)
    planner_view = edge_clearance(rollouts, grid, discs, params)  # predicted discs
    times = np.arange(params.steps + 1) * params.dt
    assert np.array_equal(planner_view,
                          world.clearance(rollouts[:, :, :2], times=times) - params.robot_radius)
    # the metric, fed the same instants as an episode record, finds the same minimum
    path = rollouts[7, :, :2]
    centres = world.centres(times)  # (N+1, J, 2)
    msd = min_edge_clearance(path, grid, params.robot_radius, centres, discs[:, 4])
    expected = world.clearance(path, times=times).min() - params.robot_radius
    assert msd == max(expected, 0.0)
    # the simulator's sub-samples: contact exactly where the World says the disc overlaps
    start, end = rollouts[7, 0, :2], rollouts[7, 1, :2]
    contact, points = _first_contact(grid, start, end, 0.6, centres[0], centres[1],
                                     discs[:, 4])
    fraction = np.linspace(0.0, 1.0, len(points))[:, None, None]
    along = centres[0][None] + fraction * (centres[1] - centres[0])[None]
    hit = World.with_radii(grid, discs[:, 4]).clearance(points, centres=along) < 0.6
    assert contact == (int(np.argmax(hit)) if hit.any() else -1)


def test_segment_bound_by_hand(each_backend, open_grid):
    """From (5, 5) to (5.3, 5) in 0.1 s; a disc r = 0.2 at (5.15, 5.5) moving at 1 m/s."""
    world = World(open_grid, np.array([[5.15, 5.5, 0.6, 0.8, 0.2]]))
    bound = world.segment_bound(np.array([5.0, 5.0]), np.array([[5.3, 5.0]]), 0.1)
    # static: (5.0 + 4.7 - 0.3) / 2 = 4.7 (the map edge at x = 10); the disc: both ends are
    # hypot(0.15, 0.5) from its centre, so ((d - 0.2) * 2 - 0.3) / 2 - 1.0 * 0.1
    d = np.hypot(0.15, 0.5)
    np.testing.assert_allclose(bound, [(2 * (d - 0.2) - 0.3) / 2 - 0.1], atol=1e-12)
    # the disc's true distance along the segment stays above the bound (at the midpoint,
    # where it is smallest, after the disc moved toward it for at most 0.1 s)
    assert bound[0] < 0.5 - 0.2 - 0.1
    rollouts = rollout(np.array([5.0, 5.0, 0.0, 0.0, 0.0]), np.array([[3.0, 0.0]]), dt=0.1,
                       steps=2)
    params = Params()
    assert first_period_clearance(rollouts, open_grid, world.discs, params) == pytest.approx(
        bound - params.robot_radius)


def test_only_the_backend_knows_numba():
    """No caller branches on the backend: numba is imported in mcdwa/backend/ alone, and no
    module outside it names an implementation module."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        if path.parent.name == "backend":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if isinstance(node, ast.ImportFrom):
                names += [alias.name for alias in node.names]
            if any(n.split(".")[0] == "numba" or n.endswith("_impl") or n == "kernels"
                   for n in names):
                offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert offenders == []
