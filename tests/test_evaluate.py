"""Evaluation: rejection attribution, normalisation, choice, context pieces, Decision."""

import json
import math

import numpy as np
import pytest

from mcdwa.dwa.constraints import CONSTRAINTS, admissibility
from mcdwa.dwa.evaluate import (
    Decision,
    as_obstacle_array,
    build_context,
    choose,
    edge_clearance,
    local_path_segment,
    normalise,
    path_heading,
    weigh,
)
from mcdwa.dwa.params import Params
from mcdwa.dwa.planners import make_planner
from mcdwa.dwa.window import Window
from mcdwa.geometry import simplify_polyline
from mcdwa.maps.grid import GridMap

pytestmark = pytest.mark.usefixtures("each_backend")  # every installed compute backend

P = Params()


# ------------------------------------------------------- rejection reasons
def as_margins(masks):
    """Margins +0.5 where a mask holds, -0.5 where it does not."""
    return {name: np.where(mask, 0.5, -0.5) for name, mask in masks.items()}


def test_rejection_reason_is_first_failing_in_constraints_order():
    # candidate j fails CONSTRAINTS[j:], so its first failure is CONSTRAINTS[j];
    # candidate 5 passes everything, candidate 6 fails only the last one
    names = list(CONSTRAINTS)
    count = len(names) + 2
    masks = {name: np.ones(count, dtype=bool) for name in names}
    for j in range(len(names)):
        for name in names[j:]:
            masks[name][j] = False
    masks[names[-1]][count - 1] = False
    admissible, rejected_by = admissibility(as_margins(masks))
    assert rejected_by.tolist() == [*names, "", names[-1]]
    assert admissible.tolist() == [False] * len(CONSTRAINTS) + [True, False]
    assert admissible.dtype == bool


def test_rejection_reason_named_cases():
    masks = {name: np.ones(3, dtype=bool) for name in CONSTRAINTS}
    masks["kinematic"][0] = masks["collision"][0] = False  # kinematic comes first
    masks["lateral"][1] = masks["braking"][1] = False  # lateral comes before braking
    masks["dynamic"][2] = masks["lateral"][2] = False  # dynamic before lateral
    _, rejected_by = admissibility(as_margins(masks))
    assert rejected_by.tolist() == ["kinematic", "lateral", "dynamic"]


# ------------------------------------------------------------- normalise
RAW = np.array([1.0, 2.0, 3.0, 10.0])
ADM = np.array([True, True, True, False])


def test_normalise_minmax_uses_admissible_reference():
    # reference min 1, max 3 (10 is not admissible): (raw - 1) / 2
    assert normalise(RAW, ADM, "minmax") == pytest.approx([0.0, 0.5, 1.0, 4.5])


def test_normalise_minmax_span_floor():
    # spread 0.1 below the floor 1.0: 1 - (0.1 - raw) / 1.0
    out = normalise(np.array([0.0, 0.05, 0.1]), np.ones(3, bool), "minmax", span_floor=1.0)
    assert out == pytest.approx([0.9, 0.95, 1.0])
    # a floor below the spread changes nothing
    assert normalise(RAW, ADM, "minmax", span_floor=0.5) == pytest.approx([0.0, 0.5, 1.0, 4.5])


def test_normalise_sum():
    # Σ|1, 2, 3| = 6
    assert normalise(RAW, ADM, "sum") == pytest.approx([1 / 6, 2 / 6, 3 / 6, 10 / 6])
    # negative raw values: Σ|-1, -3| = 4
    neg = normalise(np.array([-1.0, -3.0]), np.ones(2, bool), "sum")
    assert neg == pytest.approx([-0.25, -0.75])
    assert normalise(np.zeros(3), np.ones(3, bool), "sum").tolist() == [0.0, 0.0, 0.0]


def test_normalise_none_is_a_copy():
    out = normalise(RAW, ADM, "none")
    assert out.tolist() == [1.0, 2.0, 3.0, 10.0]
    out[0] = 99.0
    assert RAW[0] == 1.0


def test_normalise_constant_term_is_zero():
    # constant (2) on the admissible set, although the rejected candidate differs
    out = normalise(np.array([2.0, 2.0, 5.0]), np.array([True, True, False]), "minmax")
    assert out.tolist() == [0.0, 0.0, 0.0]
    # "constant" is relative: a 1e-7 spread is below 1e-12 * |max| = 1e-6 near 1e6
    tiny = normalise(np.array([1e6, 1e6 + 1e-7]), np.ones(2, bool), "minmax")
    assert tiny.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("method", ["minmax", "sum", "none"])
@pytest.mark.parametrize("some_admissible", [True, False])
def test_weigh_is_normalise_times_weight_summed_in_term_order(each_backend, method,
                                                              some_admissible):
    """The one-call weighing gives, byte for byte, what the per-term formula gives:
    normalise each term, multiply by its weight, add the terms in order."""
    rng = np.random.default_rng(11)
    keys = ["a", "b", "c", "d"]
    scales = [1.0, 1e3, 1e-4, 2.0]
    raw = {key: rng.normal(size=50) * scale for key, scale in zip(keys, scales, strict=True)}
    raw["d"] = np.full(50, 4.0)  # constant: normalises to 0
    admissible = rng.random(50) < 0.4 if some_admissible else np.zeros(50, dtype=bool)
    floors = {"a": 0.0, "b": 5e3, "c": 0.0, "d": 1.0}
    weights = {"a": 1.0, "b": 0.5, "c": 2.0, "d": 3.0}
    normalised, weighted, total = weigh(raw, admissible, method, floors, weights)
    expected_total = None
    for key in keys:
        expected = normalise(raw[key], admissible, method, span_floor=floors[key])
        assert normalised[key].tobytes() == expected.tobytes()
        assert weighted[key].tobytes() == (weights[key] * expected).tobytes()
        expected_total = (weights[key] * expected if expected_total is None
                          else expected_total + weights[key] * expected)
    assert total.tobytes() == expected_total.tobytes()
    if method == "minmax":  # the best reference candidate of a term normalises to 1
        reference = admissible if some_admissible else np.ones(50, dtype=bool)
        assert normalised["a"][reference].max() == 1.0
    assert weigh({}, admissible, method, {}, {})[2].tolist() == [0.0] * 50


def test_normalise_no_admissible_uses_all():
    assert normalise(np.array([1.0, 3.0]), np.zeros(2, bool), "minmax") == pytest.approx(
        [0.0, 1.0])


# ---------------------------------------------------------------- choose
def test_choose_best_runner_up_and_ties():
    everyone = np.ones(4, bool)
    # 3 and 3 tie: the lower index (1) wins, 2 is runner-up
    assert choose(np.array([1.0, 3.0, 3.0, 2.0]), everyone) == (1, 2)
    # the best total (index 1) is not admissible
    assert choose(np.array([1.0, 5.0, 3.0, 3.0]), np.array([True, False, True, True])) == (2, 3)
    assert choose(np.array([1.0, 5.0]), np.array([True, False])) == (0, -1)
    assert choose(np.array([1.0, 5.0]), np.zeros(2, bool)) == (-1, -1)
    # an all-equal total picks index 0
    assert choose(np.zeros(5), np.ones(5, bool)) == (0, 1)


# -------------------------------------------------------- edge clearance
def line_rollout():
    """One candidate: (5, 5), (5.1, 5), (5.2, 5) in the middle of the open map."""
    out = np.zeros((1, 3, 5))
    out[0, :, 0] = [5.0, 5.1, 5.2]
    out[0, :, 1] = 5.0
    return out


def test_edge_clearance_static_map_only(open_grid):
    ec = edge_clearance(line_rollout(), open_grid, np.zeros((0, 5)), P)
    # nearest map edges: 5.0, min(5.1 to x=0 ... 4.9 to x=10), 4.8 to x=10; minus radius 0.4
    assert ec[0] == pytest.approx([4.6, 4.5, 4.4])


def test_edge_clearance_snapshot_vs_prediction(open_grid):
    obstacle = as_obstacle_array([[6.0, 5.0, -1.0, 0.0, 0.2]])  # moving toward the robot
    snapshot = edge_clearance(line_rollout(), open_grid, obstacle, P)
    # snapshot at x = 6: centre gaps 1.0, 0.9, 0.8 - 0.2 - 0.4 -> 0.4, 0.3, 0.2
    assert snapshot[0] == pytest.approx([0.4, 0.3, 0.2])
    predicted = edge_clearance(line_rollout(), open_grid, obstacle,
                               P.replace(predict_obstacles=True))
    # at t = 0, 0.1, 0.2 the obstacle is at x = 6.0, 5.9, 5.8: gaps 1.0, 0.8, 0.6 -> 0.4, 0.2, 0.0
    assert predicted[0] == pytest.approx([0.4, 0.2, 0.0], abs=1e-12)


def test_edge_clearance_nearest_of_several_obstacles(open_grid):
    obstacles = as_obstacle_array([[6.0, 5.0, 0.0, 0.0, 0.2], [5.1, 5.5, 0.0, 0.0, 0.1]])
    ec = edge_clearance(line_rollout(), open_grid, obstacles, P)
    # second obstacle: gaps hypot(0.1, 0.5) = 0.5099, 0.5, 0.5099 - 0.1 - 0.4
    #   -> 0.0099, 0.0, 0.0099; first obstacle: 0.4, 0.3, 0.2 -> element-wise minimum
    second = math.hypot(0.1, 0.5) - 0.5
    assert ec[0] == pytest.approx([second, 0.0, second], abs=1e-12)


def test_as_obstacle_array_validation():
    assert as_obstacle_array(None).shape == (0, 5)
    assert as_obstacle_array([]).shape == (0, 5)
    with pytest.raises(ValueError, match="shape"):
        as_obstacle_array([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="radius"):
        as_obstacle_array([[1.0, 2.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="finite"):
        as_obstacle_array([[np.nan, 2.0, 0.0, 0.0, 0.3]])


# --------------------------------------------------------- path segment
PATH = np.array([[float(i), 0.0] for i in range(10)])  # (0,0) .. (9,0)


def test_local_path_segment_nearest_and_length():
    p = P.replace(path_points=4)
    local, nearest = local_path_segment(PATH, np.array([3.2, 0.4, 0.0, 0.0, 0.0]), p)
    assert nearest == 3  # (3, 0) is 0.447 m away, (4, 0) 0.894 m
    assert local.tolist() == [[3.0, 0.0], [4.0, 0.0], [5.0, 0.0], [6.0, 0.0]]


def test_local_path_segment_truncates_at_path_end():
    p = P.replace(path_points=4)
    local, nearest = local_path_segment(PATH, np.array([7.4, -0.2]), p)
    assert nearest == 7
    assert local.tolist() == [[7.0, 0.0], [8.0, 0.0], [9.0, 0.0]]  # only 3 points remain
    local, nearest = local_path_segment(PATH, np.array([12.0, 0.0]), p)
    assert (nearest, local.tolist()) == (9, [[9.0, 0.0]])


def test_local_path_segment_without_path():
    local, nearest = local_path_segment(None, np.zeros(2), P)
    assert local.shape == (0, 2) and nearest == -1


def test_path_heading_global_final_vs_local():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    local = path[:2]
    # global_final: last global segment (2,0)->(2,1) points along +y
    assert path_heading(path, local) == pytest.approx(math.pi / 2)
    # local: last local segment (0,0)->(1,0) points along +x
    assert path_heading(path, local, "local") == pytest.approx(0.0)
    # a local segment of one point falls back to the global path
    assert path_heading(path, path[3:], "local") == pytest.approx(
        math.pi / 2)
    assert path_heading(None, np.zeros((0, 2))) is None
    assert path_heading(path[:1], path[:1]) is None  # one point has no direction


# ----------------------------------------------------------- simplify
def test_simplify_polyline_drops_collinear_points_only():
    pts = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [3, 3]], dtype=float)
    # (1,0) and (2,1) are collinear interior points; (2,0) and (2,2) are corners
    assert simplify_polyline(pts).tolist() == [[0, 0], [2, 0], [2, 2], [3, 3]]


def test_simplify_polyline_keeps_reversals_duplicates_and_short_inputs():
    back = np.array([[0, 0], [2, 0], [1, 0]], dtype=float)  # collinear but turning back
    assert simplify_polyline(back).tolist() == back.tolist()
    dup = np.array([[0, 0], [0, 0], [1, 0]], dtype=float)  # zero-length segment kept
    assert len(simplify_polyline(dup)) == 3
    two = np.array([[0, 0], [5, 5]], dtype=float)
    assert simplify_polyline(two).tolist() == two.tolist()


def test_simplify_polyline_keeps_small_but_real_bends():
    # 1 cm off the line: cross = 1 * 1 * sin(angle) >> 1e-6 -> kept
    pts = np.array([[0, 0], [1, 0.01], [2, 0]], dtype=float)
    assert len(simplify_polyline(pts)) == 3


def _distance_to_polyline(points, vertices):
    a, u = vertices[:-1], vertices[1:] - vertices[:-1]
    t = np.clip(((points[:, None] - a) * u).sum(-1) / (u * u).sum(-1), 0.0, 1.0)
    e = points[:, None] - a - t[..., None] * u
    return np.sqrt((e * e).sum(-1)).min(axis=1)


def test_simplify_polyline_keeps_a_dense_gentle_arc():
    # 40 points 1 cm apart on a circle of radius 1000 m turn by s / R = 1e-5 rad at each
    # point, more than the 1e-6 rad tolerance: nothing may be dropped (dropping them all
    # would leave a chord with a sagitta of L² / (8 R) = 0.39² / 8000 = 1.9e-5 m)
    radius, spacing = 1000.0, 0.01
    angles = np.arange(40) * spacing / radius
    pts = np.stack([radius * np.sin(angles), radius * (1 - np.cos(angles))], axis=1)
    simplified = simplify_polyline(pts)
    assert len(simplified) == 40
    assert _distance_to_polyline(pts, simplified).max() <= 1e-9


# ----------------------------------------------------------- build_context
def test_build_context(open_grid):
    path = np.array([[4.0, 5.0], [5.0, 5.0], [6.0, 5.0], [7.0, 5.0], [7.0, 6.0]])
    state = np.array([5.1, 5.2, 0.0, 0.0, 0.0])
    p = P.replace(path_points=4)
    rollouts = line_rollout()
    ctx = build_context(state, rollouts, open_grid, path, np.array([7.0, 6.0]),
                        np.zeros((0, 5)), np.zeros((0, 2)), p)
    # nearest (5, 5); 4 points (5,5), (6,5), (7,5), (7,6); (6,5) is collinear
    assert ctx.local_path.tolist() == [[5, 5], [6, 5], [7, 5], [7, 6]]
    assert ctx.local_polyline.tolist() == [[5, 5], [7, 5], [7, 6]]
    assert ctx.path_heading == pytest.approx(math.pi / 2)  # last global segment points +y
    assert ctx.edge_clearance[0] == pytest.approx([4.6, 4.5, 4.4])
    assert ctx.goal.tolist() == [7.0, 6.0]  # the final goal itself
    assert ctx.path_remaining == pytest.approx(3.0)  # (5,5) -> (7,5) -> (7,6)


def test_build_context_goal_source_path_lookahead(open_grid):
    path = np.array([[4.0, 5.0], [5.0, 5.0], [6.0, 5.0], [7.0, 5.0], [7.0, 6.0]])
    p = P.replace(path_points=2)
    ctx = build_context(np.array([5.1, 5.2, 0.0, 0.0, 0.0]), line_rollout(), open_grid, path,
                        np.array([7.0, 6.0]), np.zeros((0, 5)), np.zeros((0, 2)), p)
    # P_local = (5, 5), (6, 5): a term with goal_source path_lookahead aims at its last point
    assert ctx.local_path.tolist() == [[5.0, 5.0], [6.0, 5.0]]
    assert ctx.goal_for("path_lookahead").tolist() == [6.0, 5.0]
    view = ctx.for_term({"goal_source": "path_lookahead"})
    assert view.goal.tolist() == [6.0, 5.0] and view.path_remaining is None
    assert ctx.for_term({"goal_source": "path_progress"}).path_remaining == pytest.approx(3.0)
    assert ctx.for_term({}).goal.tolist() == [7.0, 6.0]  # a term without the option: final
    # without a path there is no lookahead point: the goal stays
    ctx = build_context(np.array([5.1, 5.2, 0.0, 0.0, 0.0]), line_rollout(), open_grid, None,
                        np.array([7.0, 6.0]), np.zeros((0, 5)), np.zeros((0, 2)), p)
    assert ctx.goal_for("path_lookahead").tolist() == [7.0, 6.0]


def two_cell_grid():
    """8 x 8 cells of 1 m, blocked A = [7, 8] x [4, 5] (row 4, col 7), B = [6, 7] x [2, 3]."""
    occ = np.zeros((8, 8), dtype=bool)
    occ[4, 7] = occ[2, 6] = True
    return GridMap.from_array(occ, 1.0)


def test_edge_clearance_uses_exact_map_clearance():
    # (4.99, 4.99) is 7 - 4.99 = 2.01 m from A, hypot(1.01, 1.99) = 2.2316 m from B;
    # the centre of its cell (4.5, 4.5) is nearer to B. Edge clearance = 2.01 - 0.4 = 1.61
    rollouts = np.zeros((1, 2, 5))
    rollouts[0, :, :2] = 4.99
    ec = edge_clearance(rollouts, two_cell_grid(), np.zeros((0, 5)), P)
    assert ec[0] == pytest.approx([1.61, 1.61], abs=1e-9)


# --------------------------------------------------------------- Decision
def hand_decision():
    raw = {"heading": np.array([1.0, 2.0, 3.0]), "velocity": np.array([0.1, 0.2, 0.3])}
    normalised = {"heading": np.array([0.0, 0.5, 1.0]), "velocity": np.array([0.0, 0.5, 1.0])}
    weights = {"heading": 2.0, "velocity": 0.5}
    weighted = {k: weights[k] * normalised[k] for k in raw}  # heading [0, 1, 2], v [0, .25, .5]
    constraints = {name: np.ones(3, dtype=bool) for name in CONSTRAINTS}
    constraints["braking"][1] = False
    constraints["kinematic"][2] = False
    admissible, rejected_by = admissibility(as_margins(constraints))
    return Decision(
        planner="dwa", controls=np.array([[0.1, 0.0], [0.2, 0.1], [0.3, -0.1]]),
        rollouts=np.zeros((3, 2, 5)), raw=raw, normalised=normalised, weighted=weighted,
        weights=weights, total=weighted["heading"] + weighted["velocity"],
        constraints=constraints, admissible=admissible, rejected_by=rejected_by,
        best=0, runner_up=-1, command=np.array([0.1, 0.0]), status="ok",
        window=Window(0.1, 0.3, -0.1, 0.1, True), local_path=np.array([[0.0, 0.0]]),
        path_heading=0.25)


def test_decision_breakdown_and_summary():
    decision = hand_decision()
    assert decision.term_keys == ["heading", "velocity"]
    assert decision.breakdown(2)["heading"] == {
        "raw": 3.0, "normalised": 1.0, "weight": 2.0, "weighted": 2.0}
    data = json.loads(json.dumps(decision.to_dict()))
    assert data["candidate_count"] == 3
    assert data["admissible_count"] == 1
    assert data["rejected_counts"] == {"kinematic": 1, "dynamic": 0, "lateral": 0,
                                       "braking": 1, "collision": 0}
    assert data["command"] == {"v": 0.1, "yaw_rate": 0.0}
    assert data["best_breakdown"]["velocity"] == {
        "raw": 0.1, "normalised": 0.0, "weight": 0.5, "weighted": 0.0}
    assert data["window"] == {"v": [0.1, 0.3], "yaw_rate": [-0.1, 0.1], "feasible": True}
    assert "candidates" not in data


def test_decision_to_dict_with_candidates():
    data = json.loads(json.dumps(hand_decision().to_dict(include_candidates=True)))
    cand = data["candidates"]
    assert cand["rejected_by"] == ["", "braking", "kinematic"]
    assert cand["admissible"] == [True, False, False]
    assert cand["total"] == pytest.approx([0.0, 1.25, 2.5])  # 2 * [0, .5, 1] + .5 * [0, .5, 1]
    assert cand["terms"]["heading"] == {"raw": [1.0, 2.0, 3.0], "normalised": [0.0, 0.5, 1.0],
                                        "weighted": [0.0, 1.0, 2.0]}
    assert cand["terms"]["velocity"]["weighted"] == pytest.approx([0.0, 0.25, 0.5])
    assert np.array(cand["rollouts"]).shape == (3, 2, 5)
    no_rollouts = hand_decision().to_dict(include_candidates=True, include_rollouts=False)
    assert "rollouts" not in no_rollouts["candidates"]


def test_decision_without_best_has_no_breakdown():
    decision = hand_decision()
    decision.best = -1
    assert decision.to_dict()["best_breakdown"] is None


def test_real_decision_is_json_serialisable(open_grid):
    planner = make_planner("mc-dwa-literal", v_samples=3, yaw_rate_samples=4)
    path = np.array([[5.0, 5.0], [6.0, 5.0], [7.0, 5.0], [7.0, 6.0]])
    decision = planner.step([5.0, 5.0, 0.0, 0.5, 0.0], open_grid, path, (7.0, 6.0),
                            obstacles=[[8.0, 8.0, 0.0, -0.5, 0.3]], history=[[0.46, 0.0]])
    data = json.loads(json.dumps(decision.to_dict(include_candidates=True)))
    assert data["candidate_count"] == 12  # 3 * 4
    assert set(data["candidates"]["terms"]) == {
        "dual_heading", "goal_attraction", "path_adherence", "curvature_variation",
        "jerk_linear", "jerk_angular"}
    for term in data["candidates"]["terms"].values():
        assert set(term) == {"raw", "normalised", "weighted"}
        assert all(len(values) == 12 for values in term.values())
    assert data["path_heading"] == pytest.approx(math.pi / 2)
    assert np.array(data["candidates"]["rollouts"]).shape == (12, 21, 5)


def test_path_heading_ignores_repeated_end_point():
    # the last real segment (0,0)->(0,1) points along +y; the repeated (0,1) adds nothing
    path = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    assert path_heading(path, path) == pytest.approx(math.pi / 2)
