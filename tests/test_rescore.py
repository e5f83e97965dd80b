"""Re-scoring a frozen cycle, the exact weight sensitivity and constraint margins."""

from __future__ import annotations

import numpy as np
import pytest

from mcdwa import CONSTRAINTS, Decision, ParameterError, load_map, make_planner
from mcdwa.dwa.margins import constraint_margins
from mcdwa.dwa.rescore import rescore
from mcdwa.dwa.sensitivity import weight_sensitivity
from mcdwa.dwa.window import Window
from mcdwa.maps.bundled import resolve_map


def two_term_decision(admissible=(True, True, True)) -> Decision:
    """Three candidates; heading n = [1, 0, 0.5] at weight 2, clearance n = [0, 1, 0.2] at 1.

    Totals 2·n_h + n_c = [2, 1, 1.2]: candidate 0 chosen, 2 runner-up.
    """
    normalised = {"heading": np.array([1.0, 0.0, 0.5]), "clearance": np.array([0.0, 1.0, 0.2])}
    weights = {"heading": 2.0, "clearance": 1.0}
    weighted = {k: weights[k] * n for k, n in normalised.items()}
    rollouts = np.zeros((3, 3, 5))
    rollouts[:, :, 3] = np.array([0.1, 0.2, 0.3])[:, None]  # v of each candidate
    rollouts[:, :, 4] = np.array([0.0, 0.5, -0.5])[:, None]  # yaw rate
    return Decision(
        planner="dwa", controls=rollouts[:, 1, 3:5].copy(), rollouts=rollouts,
        raw={k: n * 10 for k, n in normalised.items()}, normalised=normalised,
        weighted=weighted, weights=weights, total=weighted["heading"] + weighted["clearance"],
        constraints={name: np.ones(3, bool) for name in CONSTRAINTS},
        admissible=np.array(admissible), rejected_by=np.array(["", "", ""], dtype="<U10"),
        best=0, runner_up=2, command=np.array([0.1, 0.0]), status="ok",
        window=Window(0.0, 1.0, -1.0, 1.0, True))


def test_rescore_by_hand():
    decision = two_term_decision()
    again = rescore(decision, {"clearance": 3.0})  # totals [2, 3, 1.6]
    np.testing.assert_allclose(again.total, [2.0, 3.0, 1.6])
    assert (again.best, again.runner_up) == (1, 0)
    np.testing.assert_allclose(again.command, [0.2, 0.5])
    np.testing.assert_allclose(again.weighted["clearance"], [0.0, 3.0, 0.6])
    assert again.weights == {"heading": 2.0, "clearance": 3.0}
    assert again.rollouts is decision.rollouts and again.normalised is decision.normalised
    assert decision.best == 0 and decision.weights["clearance"] == 1.0  # the original kept


def test_rescore_refuses_unknown_and_out_of_range_weights():
    decision = two_term_decision()
    with pytest.raises(ParameterError, match="'energy'.*heading, clearance"):
        rescore(decision, {"energy": 1.0})
    with pytest.raises(ParameterError, match=r"clearance = -1.*\[0.0, 100.0\]"):
        rescore(decision, {"clearance": -1.0})


def test_sensitivity_by_hand():
    # clearance: slopes n_ck - n_c0 = [0, 1, 0.2], gaps [0, 1, 0.8] -> candidate 1 at
    # Δ = 1/1 = 1 (candidate 2 only at 0.8/0.2 = 4); no decrease overtakes.
    # heading: slopes [0, -1, -0.5] -> decreasing, candidate 1 at Δ = -1 (2 at -1.6).
    table = weight_sensitivity(two_term_decision())
    assert table["clearance"] == {"weight": 1.0, "decrease": None,
                                  "increase": {"delta": 1.0, "weight": 2.0, "candidate": 1}}
    assert table["heading"] == {"weight": 2.0, "increase": None,
                                "decrease": {"delta": -1.0, "weight": 1.0, "candidate": 1}}


def test_sensitivity_skips_rejected_candidates_and_respects_the_range():
    table = weight_sensitivity(two_term_decision(admissible=(True, False, True)))
    # without candidate 1: clearance must rise by 0.8 / 0.2 = 4 for candidate 2
    assert table["clearance"]["increase"] == {"delta": pytest.approx(4.0),
                                              "weight": pytest.approx(5.0), "candidate": 2}
    # heading: 2 -> 2 - 1.6 = 0.4 for candidate 2
    assert table["heading"]["decrease"]["candidate"] == 2
    assert table["heading"]["decrease"]["weight"] == pytest.approx(0.4)
    narrow = weight_sensitivity(two_term_decision(admissible=(True, False, True)),
                                weight_range=(0.0, 4.0))
    assert narrow["clearance"]["increase"] is None  # 5 is outside [0, 4]


def test_sensitivity_ties_go_to_the_steepest_then_the_lowest_index():
    decision = two_term_decision()
    # three candidates overtaking at the same Δ = 1: slopes 1 (k=1) and 2 (k=2)
    decision.normalised["clearance"] = np.array([0.0, 1.0, 2.0])
    decision.total = np.array([2.0, 1.0, 0.0])
    assert weight_sensitivity(decision)["clearance"]["increase"]["candidate"] == 2


@pytest.fixture(scope="module")
def real_cycle():
    grid = load_map(resolve_map("door_00"))
    planner = make_planner("mc-dwa", v_samples=8, yaw_rate_samples=15)
    state = np.array([*grid.start, 0.5, 0.0])
    path = planner.plan_path(grid, state[:2], grid.goal)
    return planner.step(state, grid, path, grid.goal), grid, planner, state


def test_sensitivity_matches_rescoring_a_real_cycle(real_cycle):
    decision = real_cycle[0]
    table = weight_sensitivity(decision)
    assert set(table) == set(decision.term_keys)
    checked = 0
    for key, row in table.items():
        for name in ("increase", "decrease"):
            entry = row[name]
            if entry is None:
                continue
            delta = entry["delta"]
            before = rescore(decision, {key: row["weight"] + 0.999 * delta})
            after = rescore(decision, {key: min(max(row["weight"] + 1.001 * delta, 0.0), 100.0)})
            assert before.best == decision.best, (key, name)
            assert after.best == entry["candidate"] != decision.best, (key, name)
            checked += 1
    assert checked >= 2


def test_rescore_with_the_same_weights_is_the_planner_decision(real_cycle):
    decision, grid, planner, state = real_cycle
    again = rescore(decision, decision.weights)
    np.testing.assert_allclose(again.total, decision.total)
    assert (again.best, again.runner_up) == (decision.best, decision.runner_up)
    np.testing.assert_allclose(again.command, decision.command)
    # ... and a changed weight gives what the planner itself decides with it
    changed = planner.with_params(path_adherence=5.0)
    path = planner.plan_path(grid, state[:2], grid.goal)
    fresh = changed.step(state, grid, path, grid.goal)
    np.testing.assert_allclose(rescore(decision, {"path_adherence": 5.0}).total, fresh.total)


def test_margins_by_hand(real_cycle):
    decision, grid, planner, state = real_cycle
    params = planner.params
    k = decision.best
    margins = constraint_margins(decision, k)
    assert list(margins) == list(CONSTRAINTS)
    v, w = decision.controls[k]
    # dynamic, in seconds to spare: the smaller of T - |v - v0|/a_max and
    # T - |ω - ω0|/yaw_accel_max, T the reach time (MC-DWA ramps over the horizon)
    assert params.rollout_model == "ramp"
    expected = min(params.horizon - abs(v - 0.5) / params.accel_max,
                   params.horizon - abs(w) / params.yaw_accel_max)
    assert margins["dynamic"]["margin"] == pytest.approx(expected)
    assert margins["dynamic"]["unit"] == "s"
    assert all(m["satisfied"] for m in margins.values())  # the chosen one is admissible
    assert margins["collision"]["margin"] > 0 and margins["braking"]["margin"] >= -1e-9
    rejected = np.flatnonzero(~decision.admissible)
    for index in rejected[:20]:
        reason = decision.rejected_by[index]
        margin = constraint_margins(decision, index)[reason]
        assert not margin["satisfied"]
        assert margin["margin"] < 0, (index, reason, margin)  # broken: negative
    for index in np.flatnonzero(decision.admissible)[:20]:  # kept: not negative
        margins = constraint_margins(decision, index)
        assert all(m["margin"] >= 0 for m in margins.values())
    with pytest.raises(ValueError, match="candidate index 120 is outside"):
        constraint_margins(decision, 120)
