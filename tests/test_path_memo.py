"""Path-derived values carried across cycles (``PathMemo``): the same decisions as cycles
that compute them afresh, and recomputed when the path, i* or M changes."""

import copy

import numpy as np
import pytest

from mcdwa import make_planner
from mcdwa.dwa.evaluate import Cycle, PathMemo

PRESETS = ("dwa", "e-dwa", "fuzzy-dwa", "pred-dwa", "mc-dwa", "mc-dwa-literal", "dwb",
           "ros-dwa", "dwa-fox")


def curved_path() -> np.ndarray:
    """A straight run, a quarter circle and a straight run again, 0.1 m apart."""
    run = np.stack([np.linspace(1.0, 4.0, 31), np.full(31, 2.0)], axis=1)
    angle = np.linspace(-np.pi / 2, 0.0, 24)[1:]
    arc = np.stack([4.0 + 1.5 * np.cos(angle), 3.5 + 1.5 * np.sin(angle)], axis=1)
    rise = np.stack([np.full(30, 5.5), np.linspace(3.6, 6.5, 30)], axis=1)
    return np.concatenate([run, arc, rise])


def fields(decision) -> dict:
    out = {"best": decision.best, "runner_up": decision.runner_up,
           "status": decision.status, "command": decision.command.tobytes(),
           "total": decision.total.tobytes(), "admissible": decision.admissible.tobytes(),
           "rejected_by": decision.rejected_by.tolist(),
           "local_path": decision.local_path.tobytes()}
    for group in ("raw", "normalised", "weighted", "margins", "constraints"):
        out[group] = {key: value.tobytes() for key, value in getattr(decision, group).items()}
    return out


@pytest.mark.parametrize("name", PRESETS)
def test_carried_values_give_the_decisions_of_fresh_cycles(name, open_grid, each_backend):
    path = curved_path()
    goal = path[-1]
    carried = make_planner(name, v_samples=7, yaw_rate_samples=9)
    rng = np.random.default_rng(7)
    # repeated path indices: i* stays (values carried) or moves (a new key)
    for index in (0, 0, 3, 3, 3, 40, 40, 41, 80, 80):
        x, y = path[index] + rng.uniform(-0.01, 0.01, 2)
        state = np.array([x, y, rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 0.6),
                          rng.uniform(-0.4, 0.4)])
        history = rng.uniform(-0.2, 0.6, (3, 2))
        fresh = make_planner(name, v_samples=7, yaw_rate_samples=9)  # an empty memo
        got = carried.step(state, open_grid, path, goal, history=history)
        want = fresh.step(state, open_grid, path, goal, history=history)
        assert fields(got) == fields(want), (name, index)


def test_a_changed_path_or_index_starts_afresh():
    path = curved_path()
    memo = PathMemo()
    first = memo.values_for(path, 3, 40)
    first["local_polyline"] = "kept"
    assert memo.values_for(path.copy(), 3, 40) is first  # equal bytes: the same values
    assert memo.values_for(path, 4, 40) == {}
    assert memo.values_for(path, 4, 40) is not first
    moved = path.copy()
    moved[-1, 0] += 1e-12  # one last bit
    assert memo.values_for(moved, 4, 40) == {}
    assert memo.values_for(moved, 4, 41) == {}


def test_a_path_changed_in_place_is_not_served_stale_values(open_grid):
    path = curved_path()
    params = make_planner("mc-dwa").params
    memo = PathMemo()
    state = np.array([*path[10], 0.0, 0.3, 0.0])

    def remaining(points):
        return Cycle(state=state, goal=points[-1], params=params, path=points,
                     memo=memo).path_remaining

    before = remaining(path)
    path[-1] += (0.0, 10.0)  # the same array, 10 m longer at its end
    after = remaining(path)
    assert after == pytest.approx(before + 10.0)


def test_carried_arrays_are_read_only_and_copies_do_not_share_the_memo(open_grid):
    path = curved_path()
    planner = make_planner("mc-dwa", v_samples=5, yaw_rate_samples=5)
    planner.step(np.array([*path[5], 0.0, 0.3, 0.0]), open_grid, path, path[-1])
    polyline = planner._path_memo()._entry[1]["local_polyline"]
    assert len(polyline) < planner.params.path_points  # collinear points dropped
    with pytest.raises(ValueError):
        polyline[0, 0] = 0.0
    duplicate = copy.copy(planner)  # through __getstate__: a memo of its own
    assert "_memo" not in duplicate.__dict__
    assert duplicate == planner
    assert duplicate._path_memo() is not planner._path_memo()
