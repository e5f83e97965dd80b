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


# --------------------------------------------------------------------- MPPI (issue 20)
def three_sample_mppi_decision():
    """Three samples of T = 2 constant controls (v, ω) = (0.1, 0), (0.2, 0.5), (0.3, -0.5);
    critic a (power 1) raw [1, 0, 2] at weight 1, critic b (power 2) raw [0, 1, 0.5] at
    weight 2, control costs [0, 0, 0.5]: costs a [1, 0, 2], b (2 r)² = [0, 4, 1], totals
    [1, 4, 3.5]; temperature 1. T - 1 < 20 (no smoothing) and wide limits (no clipping):
    the new sequence is the softmax-weighted mean of the samples' controls."""
    from mcdwa.mppi.planner import MPPIDecision

    controls = np.array([[0.1, 0.0], [0.2, 0.5], [0.3, -0.5]])
    sequences = np.repeat(controls[:, None, :], 2, axis=1)  # (3, 2, 2)
    rollouts = np.zeros((3, 3, 5))
    rollouts[:, 1:, 3:5] = sequences
    raw = {"a": np.array([1.0, 0.0, 2.0]), "b": np.array([0.0, 1.0, 0.5])}
    weights, powers = {"a": 1.0, "b": 2.0}, {"a": 1, "b": 2}
    weighted = {k: (weights[k] * raw[k]) ** powers[k] for k in raw}
    control_costs = np.array([0.0, 0.0, 0.5])
    total = weighted["a"] + weighted["b"] + control_costs
    softmax = np.exp(-(total - total.min())) / np.exp(-(total - total.min())).sum()
    sequence = np.einsum("k,ktc->tc", softmax, sequences)
    return MPPIDecision(
        planner="mppi", controls=controls, rollouts=rollouts, raw=raw,
        normalised={k: v.copy() for k, v in raw.items()}, weighted=weighted, weights=weights,
        total=total, constraints={}, admissible=np.ones(3, bool),
        rejected_by=np.full(3, "", dtype="<U1"), best=0, runner_up=2,
        command=sequence[0].copy(), status="ok", window=Window(0.0, 1.0, -1.0, 1.0, True),
        state=np.zeros(5), sequences=sequences, softmax=softmax,
        control_costs=control_costs, sequence=sequence, temperature=1.0, powers=powers,
        base_sequence=np.zeros((2, 2)), base_history=np.zeros((4, 2)),
        limits=(-10.0, 10.0, -10.0, 10.0), accel_limits=(-1e3, 1e3, -1e3, 1e3),
        model_dt=0.1)


def test_mppi_rescore_by_hand():
    decision = three_sample_mppi_decision()
    again = rescore(decision, {"a": 3.0, "b": 0.5})
    # costs: a 3·[1, 0, 2] = [3, 0, 6]; b (0.5·[0, 1, 0.5])² = [0, 0.25, 0.0625]; + [0, 0, 0.5]
    np.testing.assert_allclose(again.weighted["a"], [3.0, 0.0, 6.0])
    np.testing.assert_allclose(again.weighted["b"], [0.0, 0.25, 0.0625])
    np.testing.assert_allclose(again.total, [3.0, 0.25, 6.5625])
    # softmax(-(c - 0.25) / 1) = [e^-2.75, 1, e^-6.3125] / sum
    raw_weights = np.array([np.exp(-2.75), 1.0, np.exp(-6.3125)])
    expected = raw_weights / raw_weights.sum()
    np.testing.assert_allclose(again.softmax, expected)
    assert (again.best, again.runner_up) == (1, 0)  # the cheapest, then the next cheapest
    command = [expected @ [0.1, 0.2, 0.3], expected @ [0.0, 0.5, -0.5]]
    np.testing.assert_allclose(again.command, command)
    np.testing.assert_allclose(again.sequence, [command, command])
    np.testing.assert_allclose(again.next_warm_start, [command, command])
    assert again.weights == {"a": 3.0, "b": 0.5}
    # the frozen cycle itself is untouched, and its samples are shared
    assert decision.best == 0 and again.sequences is decision.sequences


def test_mppi_sensitivity_by_hand():
    table = weight_sensitivity(three_sample_mppi_decision())
    # a (power 1): cost_k = w·[1, 0, 2] + [0, 4, 1.5]; sample 1 ties at w = 4 (4 = 4);
    # lowering a only makes sample 0 cheaper than sample 2 (2w + 1.5 > w) within [0, 1]
    assert table["a"]["increase"] == {"delta": pytest.approx(3.0), "weight": pytest.approx(4.0),
                                      "candidate": 1}
    assert table["a"]["decrease"] is None
    # b (power 2): cost_k = w²·[0, 1, 0.25] + [1, 0, 2.5]; sample 1 ties when w² = 1, w = 1;
    # raising b only makes the others dearer
    assert table["b"]["decrease"] == {"delta": pytest.approx(-1.0),
                                      "weight": pytest.approx(1.0), "candidate": 1}
    assert table["b"]["increase"] is None


@pytest.fixture(scope="module")
def mppi_cycle():
    from mcdwa.mppi.planner import make_mppi_planner

    grid = load_map(resolve_map("door_00"))
    planner = make_mppi_planner("mppi-table-i", batch_size=200)
    state = np.array([*grid.start, 0.3, 0.0])
    path = planner.plan_path(grid, state[:2], grid.goal)
    return planner.step(state, grid, path, grid.goal), grid, planner, state, path


def test_mppi_rescore_is_what_the_optimizer_decides_with_the_weight(mppi_cycle):
    decision, grid, planner, state, path = mppi_cycle
    same = rescore(decision, decision.weights)
    for name in ("total", "softmax", "sequence", "command", "optimal_trajectory",
                 "next_warm_start", "control_history"):
        np.testing.assert_array_equal(getattr(same, name), getattr(decision, name), name)
    # the same cycle planned with another weight draws the same noise (seed, cycle 0):
    # re-weighting the frozen samples must give what the optimizer itself gives
    key = "mppi_path_align"
    fresh = planner.with_params(**{key: 3.0}).step(state, grid, path, grid.goal)
    np.testing.assert_array_equal(fresh.controls, decision.controls)
    again = rescore(decision, {key: 3.0})
    for name in ("total", "softmax", "sequence", "command", "optimal_trajectory"):
        np.testing.assert_allclose(getattr(again, name), getattr(fresh, name), atol=1e-12,
                                   err_msg=name)
    assert (again.best, again.runner_up) == (fresh.best, fresh.runner_up)


def test_mppi_sensitivity_matches_rescoring_a_real_cycle(mppi_cycle):
    decision = mppi_cycle[0]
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
            assert int(np.argmin(after.total)) == entry["candidate"], (key, name)
            checked += 1
    assert checked >= 2
