"""Terms with a lifecycle (configure, prepare, score, debrief, reset), a Controller that
keeps their state across cycles, the lazy per-cycle values, and DWB's Oscillation critic."""

from types import SimpleNamespace

import numpy as np
import pytest

import mcdwa
from mcdwa import BaseTerm, Option, Term, make_planner, register_term, unregister_term
from mcdwa.dwa.evaluate import Cycle
from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import TERMS


class CountingTerm(BaseTerm):
    """Raw value = how many decisions were debriefed before this cycle (same for all K)."""

    def __init__(self):
        self.calls = []
        self.debriefed = 0

    def configure(self, options):
        super().configure(options)
        self.calls.append(("configure", dict(options)))

    def prepare(self, cycle):
        self.calls.append(("prepare", len(cycle.controls)))

    def score(self, rollouts, cycle):
        self.calls.append(("score", rollouts.shape[0]))
        return np.full(rollouts.shape[0], float(self.debriefed) * self.options["gain"])

    def debrief(self, decision):
        self.calls.append(("debrief", decision.best))
        self.debriefed += 1

    def reset(self):
        self.calls.append(("reset",))
        self.debriefed = 0


@pytest.fixture
def counting():
    register_term(Term("counting", CountingTerm, "", source="test", default_weight=0.0,
                       options=(Option("gain", 1.0, min=0.0, max=10.0),)))
    yield
    unregister_term("counting")


def test_lifecycle_order_and_state_across_cycles(counting, open_grid):
    planner = make_planner("dwa", counting=0.5, **{"counting.gain": 2.0})
    controller = planner.controller()
    term = controller.terms["counting"]
    assert term.calls == [("configure", {"gain": 2.0})]
    state, goal = np.array([5.0, 5.0, 0.0, 0.0, 0.0]), np.array([8.0, 5.0])
    first = controller.plan(state, open_grid, None, goal)
    assert term.calls[1:] == [("prepare", 800), ("score", 800)]
    assert np.all(first.raw["counting"] == 0.0)
    controller.debrief(first)
    second = controller.plan(state, open_grid, None, goal)
    assert np.all(second.raw["counting"] == 2.0)  # one debrief x gain 2
    # planning again without a debrief changes nothing (the simulator previews cycles)
    assert np.all(controller.plan(state, open_grid, None, goal).raw["counting"] == 2.0)
    # a weight change keeps the memory of the terms both planners use, re-configured
    kept = controller.with_planner(planner.with_params(**{"counting.gain": 3.0}))
    assert kept.terms["counting"] is term
    assert np.all(kept.plan(state, open_grid, None, goal).raw["counting"] == 3.0)
    kept.reset()
    assert np.all(kept.plan(state, open_grid, None, goal).raw["counting"] == 0.0)
    # Planner.step has no memory: fresh instances every call
    assert np.all(planner.step(state, open_grid, None, goal).raw["counting"] == 0.0)


def test_simulation_debriefs_each_executed_cycle_once(counting, open_grid):
    planner = make_planner("dwa", counting=0.0)
    simulation = mcdwa.Simulation(open_grid, [2.0, 5.0, 0.0], [8.0, 5.0], planner)
    for _ in range(3):
        simulation.decision()  # previews: no debrief
        simulation.step()
    assert simulation._controller.terms["counting"].debriefed == 3
    simulation.rewind(1)  # forgets term memory
    assert simulation._controller.terms["counting"].debriefed == 0


def test_function_terms_see_their_own_options_and_the_cycle_is_not_mutated(open_grid):
    seen = []

    def probe(rollouts, ctx):
        seen.append(dict(ctx.options))
        return np.zeros(rollouts.shape[0])

    register_term(Term("probe", probe, options=(Option("level", 1.0, min=0.0, max=5.0),)))
    try:
        planner = make_planner("dwa", probe=1.0, **{"probe.level": 4.0})
        planner.step([5, 5, 0, 0, 0], open_grid, None, [8, 5])
        assert seen == [{"level": 4.0}]
    finally:
        unregister_term("probe")


def test_shared_values_are_computed_once_per_cycle(open_grid):
    cycle = Cycle(state=np.array([5.0, 5.0, 0.0, 0.0, 0.0]), goal=np.array([8.0, 5.0]),
                  params=Params(), rollouts=np.zeros((3, 4, 5)) + [5.0, 5.0, 0, 0, 0],
                  grid=open_grid)
    computed = []
    for _ in range(3):
        cycle.shared("probe", lambda: computed.append(1) or "value")
    assert computed == [1]
    assert cycle.edge_clearance is cycle.edge_clearance  # cached
    assert cycle.edge_clearance.shape == (3, 4)
    assert cycle.goal.tolist() == [8.0, 5.0] and cycle.local_path.shape == (0, 2)
    with pytest.raises(TypeError, match="unknown values"):
        Cycle(state=np.zeros(5), goal=np.zeros(2), params=Params(), clearance=1.0)


def test_a_class_without_the_lifecycle_is_refused():
    class NotATerm:
        pass

    with pytest.raises(mcdwa.ParameterError, match="lacks the lifecycle"):
        Term("broken", NotATerm)


# ------------------------------------------------------------------ Oscillation
def oscillation(**options):
    return TERMS["oscillation"].create(options)


def prepare_at(term, x=0.0, y=0.0, yaw=0.0):
    term.prepare(SimpleNamespace(state=np.array([x, y, yaw, 0.0, 0.0]), params=Params()))


def candidates(*commands):
    """Rollouts whose first period commands ``commands`` [(v, ω), ...]."""
    rollouts = np.zeros((len(commands), 3, 5))
    rollouts[:, 1:, 3:5] = np.asarray(commands, float)[:, None, :]
    return rollouts


def executed(v, yaw_rate):
    return SimpleNamespace(command=np.array([v, yaw_rate]))


def test_oscillation_rejects_turning_back_after_a_flip_in_place():
    term = oscillation()
    probe = candidates((0.0, 0.3), (0.0, -0.3), (0.0, 0.0), (0.2, 0.3))
    prepare_at(term)
    assert np.all(np.isinf(term.margin(probe, None)))  # nothing flipped yet
    term.debrief(executed(0.0, 0.5))  # turning left: the sign is +
    prepare_at(term, yaw=0.05)
    term.debrief(executed(0.0, -0.5))  # turned back right: + is now illegal, anchor yaw 0.05
    prepare_at(term, yaw=0.0)
    # by hand (DWB's CommandTrend): negative_only, margin = -ω; v never had a sign
    np.testing.assert_allclose(term.margin(probe, None), [-0.3, 0.3, 0.0, -0.3])
    assert np.all(term.score(probe, None) == 0.0)  # DWB's score is always 0
    # turned 0.15 rad from the anchor (<= 0.2): still restricted
    prepare_at(term, yaw=0.2)
    term.debrief(executed(0.0, -0.5))
    assert term.margin(probe, None)[0] == -0.3
    # turned 0.25 rad (> 0.2): reset, both signs allowed again
    prepare_at(term, yaw=0.3)
    term.debrief(executed(0.0, -0.5))
    assert np.all(np.isinf(term.margin(probe, None)))


def test_oscillation_tracks_yaw_rate_only_below_x_only_threshold_and_resets_by_distance():
    term = oscillation()
    prepare_at(term)
    term.debrief(executed(0.3, 0.5))  # driving: ω is not tracked (|v| > 0.05)
    term.debrief(executed(0.3, -0.5))
    probe = candidates((0.3, 0.5), (-0.1, 0.0))
    assert np.all(np.isinf(term.margin(probe, None)))
    term.debrief(executed(-0.1, 0.0))  # v flipped + -> -: positive v is now illegal
    np.testing.assert_allclose(term.margin(probe, None), [-0.3, 0.1])
    prepare_at(term, x=0.04)  # 0.04 m from the anchor (<= 0.05): kept
    term.debrief(executed(-0.1, 0.0))
    assert term.margin(probe, None)[0] == -0.3
    prepare_at(term, x=0.06)  # 0.06 m (> 0.05): reset
    term.debrief(executed(-0.1, 0.0))
    assert np.all(np.isinf(term.margin(probe, None)))


def test_oscillation_resets_by_time_when_enabled():
    term = oscillation(oscillation_reset_time=0.25, oscillation_reset_dist=-1.0,
                       oscillation_reset_angle=-1.0)
    prepare_at(term)  # dt = 0.1 s per cycle
    term.debrief(executed(0.0, 0.5))
    term.debrief(executed(0.0, -0.5))  # the flip: clock at 0
    probe = candidates((0.0, 0.5))
    for _ in range(2):  # 0.1, 0.2 s: kept
        term.debrief(executed(0.0, -0.5))
        assert term.margin(probe, None)[0] == -0.5
    term.debrief(executed(0.0, -0.5))  # 0.3 s > 0.25 s: reset
    assert np.isinf(term.margin(probe, None)[0])


def test_dwb_preset_has_oscillation_and_its_rejections_are_named(open_grid):
    planner = make_planner("dwb")
    assert planner.terms[0].term == "oscillation"
    controller = planner.controller()
    osc = controller.terms["oscillation"]
    prepare_at(osc)
    osc.debrief(executed(0.0, 0.5))
    osc.debrief(executed(0.0, -0.5))
    decision = controller.plan([5.0, 5.0, 0.0, 0.0, 0.0], open_grid, None, [5.0, 8.0])
    left = decision.controls[:, 1] > 0
    assert np.all(decision.rejected_by[left] == "oscillation")
    assert decision.command[1] <= 0
    assert decision.to_dict()["rejected_counts"]["oscillation"] == int(left.sum())


def test_term_memory_round_trips_through_json(open_grid):
    """A REST session in a shared store carries its terms' memory between workers."""
    import json

    planner = make_planner("dwb")
    first = planner.controller()
    osc = first.terms["oscillation"]
    prepare_at(osc, yaw=0.05)
    osc.debrief(executed(0.0, 0.5))
    osc.debrief(executed(0.0, -0.5))
    saved = json.loads(json.dumps(first.state()))
    assert set(saved) == {"oscillation"}  # stateless terms keep nothing
    second = planner.controller()
    second.restore(saved)
    probe = candidates((0.0, 0.3), (0.0, -0.3))
    np.testing.assert_array_equal(second.terms["oscillation"].margin(probe, None),
                                  osc.margin(probe, None))
    assert second.terms["oscillation"].margin(probe, None)[0] < 0
