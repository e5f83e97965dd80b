"""The navigator (mcdwa.nav): recoveries' motion by hand, progress and goal checks, presets,
and episodes with and without a navigator."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mcdwa
from mcdwa.experiments.sim import Simulation, simulate
from mcdwa.maps.grid import GridMap
from mcdwa.nav import (
    NAVIGATORS,
    GoalChecker,
    NavigatorConfig,
    NavigatorError,
    ProgressChecker,
    get_navigator,
)
from mcdwa.nav.recoveries import make_recovery
from mcdwa.nav.replan import Replanner

DT = 0.05


def run_recovery(kind, options, state=(0.0, 0.0, 0.0), *, is_free=lambda points: True,
                 dt=DT, limit=10_000):
    """Drive a recovery with the unicycle step the simulator uses; (cycles, final state)."""
    recovery = make_recovery(kind, kind, options, dt)
    x, y, yaw = (float(v) for v in state)
    recovery.begin(np.array([x, y, yaw, 0.0, 0.0]), 0.0)
    for cycle in range(limit):
        command = recovery.step(np.array([x, y, yaw, 0.0, 0.0]), cycle * dt, is_free)
        if command is None:
            return recovery, np.array([x, y, yaw])
        v, w = command
        x, y, yaw = x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + w * dt
    raise AssertionError("the recovery never finished")


def nav2(kind):
    return next(spec for spec in NAVIGATORS["nav2"].recoveries if spec.kind == kind).options


# ------------------------------------------------------------------ recoveries by hand
def test_spin_of_1_57_rad_takes_the_time_of_its_speed_law():
    # Nav2 defaults: v = clip(sqrt(2 * 3.2 * remaining), 0.4, 1.0). Continuous time: cruise
    # at 1 rad/s until remaining = 1 / 6.4 = 0.15625 rad (1.41375 s), decelerate at 3.2 rad/s²
    # from 1.0 to 0.4 rad/s (0.1875 s), then 0.025 rad at 0.4 rad/s (0.0625 s): 1.66375 s.
    recovery, final = run_recovery("spin", nav2("spin"))
    assert recovery.outcome == "succeeded"
    assert final[2] == pytest.approx(1.57, abs=1e-9)  # the last cycle lands on the target
    assert abs(recovery.duration - 1.66375) <= DT  # within one control cycle
    # discrete by hand at 20 Hz: 29 cycles at 1 rad/s leave 0.12 rad; then 0.876, 0.698,
    # 0.514 rad/s leave 0.0156 rad, done in a last (clipped) cycle: 33 cycles
    assert recovery.cycles == 33
    assert final[:2] == pytest.approx([0.0, 0.0])  # in place


def test_spin_turns_the_way_its_sign_says():
    recovery, final = run_recovery("spin", {**nav2("spin"), "angle": -1.0})
    assert final[2] == pytest.approx(-1.0, abs=1e-9)


def test_move_base_rotate_recovery_is_a_full_turn_within_its_tolerance():
    spec = next(s for s in NAVIGATORS["move-base"].recoveries if s.kind == "rotate")
    recovery, final = run_recovery("rotate", spec.options)
    assert recovery.outcome == "succeeded"
    assert 2 * math.pi - 0.157 <= final[2] <= 2 * math.pi - 0.157 + 1.0 * DT
    assert spec.options["max_speed"] == 1.0 and spec.options["acceleration"] == 3.2


def test_backup_distance_at_speed_takes_distance_over_speed():
    # Nav2's tree: BackUp 0.30 m at 0.05 m/s: 6 s, 120 cycles at 20 Hz, straight back
    recovery, final = run_recovery("backup", nav2("backup"), state=(1.0, 2.0, math.pi / 2))
    assert recovery.outcome == "succeeded"
    assert recovery.duration == pytest.approx(0.30 / 0.05)
    assert recovery.cycles == 120
    assert final == pytest.approx([1.0, 2.0 - 0.30, math.pi / 2], abs=1e-9)


def test_backup_stops_before_a_collision_behind():
    def free(points):  # a wall at x = -0.2
        return bool((points[:, 0] > -0.2).all())

    recovery, final = run_recovery("backup", nav2("backup"), is_free=free)
    assert recovery.outcome == "failed: collision ahead"
    # it checks 2 s ahead at 0.05 m/s = 0.1 m, so it stops 0.1 m or more from the wall
    assert -0.1 - 1e-9 <= final[0] < 0.0


def test_wait_stands_still_for_its_duration():
    recovery, final = run_recovery("wait", nav2("wait"), state=(3.0, 1.0, 0.5))
    assert recovery.cycles == 100  # 5 s at 20 Hz
    assert final == pytest.approx([3.0, 1.0, 0.5])


def test_escape_backs_up_until_its_reset_distance():
    # base_local_planner: escape_vel -0.5 m/s until 0.1 m moved: 0.1 / (0.5 * 0.05) = 4 cycles
    recovery, final = run_recovery("escape", {"speed": 0.5, "reset_distance": 0.1,
                                              "reset_angle": 0.1})
    assert recovery.cycles == 4
    assert final[0] == pytest.approx(-0.1)


def test_clear_costmap_takes_no_time():
    recovery, final = run_recovery("clear_costmap", {"reset_distance": 3.0})
    assert recovery.outcome == "succeeded" and recovery.cycles == 0


# ------------------------------------------------------------------ checkers
def test_progress_checker_fails_after_the_allowance_without_the_radius():
    checker = ProgressChecker(0.5, 10.0)
    assert checker.check(np.array([0.0, 0.0]), 0.0)  # baseline
    assert checker.check(np.array([0.4, 0.0]), 10.0)  # 0.4 m < 0.5 m, but 10 s is allowed
    assert not checker.check(np.array([0.4, 0.0]), 10.05)
    # moving more than the radius resets the baseline and its clock
    assert checker.check(np.array([0.6, 0.0]), 10.1)
    assert checker.check(np.array([0.9, 0.0]), 20.1)
    assert not checker.check(np.array([0.9, 0.0]), 20.15)


def test_progress_checker_with_no_allowance_never_fails():  # move_base oscillation_timeout 0
    checker = ProgressChecker(0.5, 0.0)
    checker.check(np.zeros(2), 0.0)
    assert checker.check(np.zeros(2), 1e6)


@pytest.mark.parametrize("latch", [False, True])
def test_goal_checker_xy_then_yaw_with_and_without_latch(latch):
    checker = GoalChecker(0.25, 0.157, latch=latch)
    goal = np.array([0.0, 0.0])
    assert not checker.reached(np.array([0.2, 0.0, 1.0]), goal, 0.0)  # xy in, yaw off by 1
    # turning drifts the robot to 0.3 m: only a latched checker still counts xy as reached
    assert checker.xy_reached(np.array([0.3, 0.0]), goal) is latch
    assert checker.reached(np.array([0.3, 0.0, 0.1]), goal, 0.0) is latch  # yaw within 0.157
    assert not checker.reached(np.array([0.3, 0.0, 0.2]), goal, 0.0)  # yaw off by 0.2
    assert checker.reached(np.array([0.1, 0.0, 0.1]), goal, None)  # a goal without a yaw


# ------------------------------------------------------------------ presets
def test_presets_carry_the_sources_defaults():
    mb, n2 = NAVIGATORS["move-base"], NAVIGATORS["nav2"]
    assert (mb.planner_frequency, mb.controller_patience, mb.planner_patience) == (20, 15, 5)
    assert mb.movement_time_allowance == 0.0 and mb.required_movement_radius == 0.5
    assert mb.escape_speed == 0.5 and mb.recovery_mode == "sequence"
    assert [s.name for s in mb.recoveries] == ["conservative_reset", "rotate_recovery",
                                               "aggressive_reset", "rotate_recovery"]
    assert n2.max_recoveries == 6 and n2.recovery_mode == "round_robin"
    assert [s.kind for s in n2.recoveries] == ["clear_costmap", "spin", "wait", "backup"]
    assert (n2.required_movement_radius, n2.movement_time_allowance) == (0.5, 10.0)
    assert NAVIGATORS["none"].is_none and not mb.is_none


def test_get_navigator_defaults_and_errors(tmp_path):
    assert get_navigator(None).name == "none"
    assert get_navigator(None, planner="move-base-dwa").name == "move-base"
    with pytest.raises(NavigatorError, match="unknown navigator 'nope'"):
        get_navigator("nope")
    with pytest.raises(NavigatorError, match="planner_frequency = -1"):
        NavigatorConfig.from_dict({"name": "x", "planner_frequency": -1})
    with pytest.raises(NavigatorError, match="kind 'fly' is not a recovery"):
        NavigatorConfig.from_dict({"name": "x", "recoveries": [{"kind": "fly"}]})
    with pytest.raises(NavigatorError, match="unknown option 'distance' of spin"):
        NavigatorConfig.from_dict({"name": "x", "recoveries": [{"kind": "spin",
                                                                "distance": 1}]})
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\nrecoveries:\n  - {kind: backup, distance: 0.2}\n")
    mine = get_navigator(str(path))
    assert mine.recoveries[0].options["distance"] == 0.2
    assert mine.recoveries[0].options["speed"] == 0.05  # Nav2's default filled in
    assert NavigatorConfig.from_dict(mine.to_dict()) == mine


# ------------------------------------------------------------------ episodes
def corridor_map() -> GridMap:
    occupancy = np.zeros((60, 100), np.int8)  # 10 x 6 m at 0.1 m
    occupancy[0, :] = occupancy[-1, :] = occupancy[:, 0] = occupancy[:, -1] = 100
    occupancy[15:45, 50] = 100  # a wall in the middle, the way round above and below
    return GridMap(occupancy, 0.1, name="wall")


@pytest.mark.parametrize("name", ["mc-dwa", "dwb", "dwa"])
def test_none_reproduces_the_episode_without_a_navigator(name):
    grid = corridor_map()
    planner = mcdwa.make_planner(name)
    plain = simulate(grid, (1.0, 3.0, 0.0), (9.0, 3.0), planner, max_steps=300)
    none = simulate(grid, (1.0, 3.0, 0.0), (9.0, 3.0), planner, max_steps=300,
                    navigator="none")
    assert none.reason == plain.reason and none.navigation is None
    np.testing.assert_array_equal(none.states, plain.states)
    np.testing.assert_array_equal(none.commands, plain.commands)


def stalled_map() -> GridMap:
    """A pocket open to the west, 1.9 m wide and 1.5 m deep; the goal beyond its east wall."""
    occupancy = np.zeros((60, 90), np.int8)  # 9 x 6 m at 0.1 m
    occupancy[0, :] = occupancy[-1, :] = occupancy[:, 0] = occupancy[:, -1] = 100
    occupancy[20:41, 40] = 100  # the pocket's east wall at x = 4.0
    occupancy[20, 25:41] = occupancy[40, 25:41] = 100  # its sides at y = 2.0 and 4.0
    return GridMap(occupancy, 0.1, name="pocket")


def test_stuck_means_stuck_after_the_recoveries_ran_out():
    # classic DWA aims at the goal, straight through the pocket's east wall: it stalls
    # facing the wall (a local minimum). Without a navigator that is "stuck" after 10 s.
    grid = stalled_map()
    planner = mcdwa.make_planner("dwa")
    start, goal = (3.2, 3.0, 0.0), (7.0, 3.0)
    alone = simulate(grid, start, goal, planner, max_steps=1500)
    assert (alone.reason, len(alone.commands)) == ("stuck", 100)  # 10 s at 0.1 s
    # BARN's move_base has oscillation_timeout 0 and this controller never fails: no
    # recovery runs and nothing gives up; the robot waits out the run (BARN's "timeout")
    barn = simulate(grid, start, goal, planner, max_steps=1500, navigator="move-base")
    assert barn.reason == "max_steps" and barn.navigation["recoveries"] == 0
    # with an oscillation timeout of 10 s, move_base runs its four default recoveries
    # (clear, rotate, clear, rotate) and then gives up: stuck after the recoveries
    patient = get_navigator("move-base").replace(movement_time_allowance=10.0)
    tried = simulate(grid, start, goal, planner, max_steps=1500, navigator=patient)
    assert tried.reason == "stuck"
    events = tried.navigation["events"]
    assert [e["name"] for e in events] == ["conservative_reset", "rotate_recovery",
                                           "aggressive_reset", "rotate_recovery"]
    assert all(e["trigger"] == "progress" for e in events)
    # each rotate is a full turn at <= 1 rad/s: at least (2 pi - 0.157) s
    assert all(e["duration"] >= 2 * math.pi - 0.157 - 1e-9 for e in events
               if e["kind"] == "rotate")
    # the first recovery starts after 10 s without 0.5 m of progress (at 0.1 s cycles)
    assert events[0]["start_time"] == pytest.approx(10.1, abs=0.11)


def test_re_planning_gets_a_stuck_robot_out():
    # a bundled training map where ros-dwa stalls on its one path (baseline: stuck after
    # 413 steps) and move_base's re-planning at 20 Hz leads it to the goal
    grid = mcdwa.load_map(str(Path(__file__).parents[1] / "maps/train/dense_03.yaml"))
    planner = mcdwa.make_planner("ros-dwa")
    alone = simulate(grid, None, None, planner, max_steps=500, seed=0)
    assert alone.reason == "stuck"
    helped = simulate(grid, None, None, planner, max_steps=500, seed=0, navigator="move-base")
    assert helped.reason == "goal"
    assert helped.navigation["replans"] == len(helped.commands) - 1  # every 0.1 s cycle
    assert helped.navigation["recoveries"] == 0


def test_the_record_counts_recoveries_replans_and_time():
    grid = stalled_map()
    planner = mcdwa.make_planner("dwa")
    sim = Simulation(grid, (3.2, 3.0, 0.0), (7.0, 3.0), planner, max_steps=800,
                     navigator="nav2")
    statuses = []
    while not sim.done:
        decision = sim.step()
        statuses.append(decision.status)
    record = sim.navigator.record
    spent = sum(e.duration for e in record.recoveries)
    # every cycle a recovery commanded is a "recovery" cycle, and only those
    assert statuses.count("recovery") * planner.params.dt == pytest.approx(spent)
    assert record.replans >= len(record.recoveries)  # a re-plan follows every recovery
    kinds = record.counts()
    assert sum(kinds.values()) == len(record.recoveries)
    if sim.reason == "stuck":  # stuck now means: after the recoveries ran out
        counted = [e for e in record.recoveries if e.name != "context clear"]
        assert len(counted) == NAVIGATORS["nav2"].max_recoveries


def test_replanner_has_the_cost_of_plan_path():
    grid = corridor_map()
    planner = mcdwa.make_planner("mc-dwa")
    replanner = Replanner()
    for start in ((1.0, 3.0), (3.0, 1.0), (6.0, 5.0)):
        fast = replanner.plan(planner, grid, np.array(start), np.array([9.0, 3.0]))
        slow = planner.plan_path(grid, start, (9.0, 3.0))
        assert fast[0] == pytest.approx(start) and fast[-1] == pytest.approx([9.0, 3.0])
        assert mcdwa.geometry.path_length(fast) == pytest.approx(
            mcdwa.geometry.path_length(slow), rel=0.05)


def test_replanner_reuses_the_last_path_only_when_nothing_it_reads_changed():
    grid = corridor_map()
    planner = mcdwa.make_planner("mc-dwa")
    goal = np.array([9.0, 3.0])
    replanner = Replanner()
    first = replanner.plan(planner, grid, np.array([1.0, 3.0]), goal)
    again = replanner.plan(planner, grid, np.array([1.0, 3.0]), goal)
    assert replanner.reused == 1 and np.array_equal(again, first)
    again[0] = (-5.0, -5.0)  # a copy: the caller's edits do not reach the cache
    fresh = Replanner().plan(planner, grid, np.array([1.0, 3.0]), goal)
    assert np.array_equal(replanner.plan(planner, grid, np.array([1.0, 3.0]), goal), fresh)
    assert replanner.reused == 2
    moved = replanner.plan(planner, grid, np.array([1.0 + 1e-9, 3.0]), goal)  # another start
    assert replanner.reused == 2 and moved[0, 0] == 1.0 + 1e-9
    other = grid.with_metadata()  # an equal grid, but another object (a new costmap version)
    assert np.array_equal(replanner.plan(planner, other, np.array([1.0, 3.0]), goal), fresh)
    assert replanner.reused == 2


def test_bench_rows_carry_the_navigator_columns(tmp_path):
    from mcdwa.experiments.bench import make_tasks, run_tasks
    from mcdwa.experiments.output import read_rows_csv, write_rows_csv

    map_path = Path(__file__).parents[1] / "maps/train/dense_03.yaml"
    rows = []
    for navigator in (None, "move-base"):
        tasks = make_tasks([map_path], ["ros-dwa"], [0], navigator=navigator)
        rows += run_tasks(tasks, workers=1).rows
    none, move_base = rows
    assert (none["navigator"], none["recoveries"], none["replans"]) == ("none", 0, 0)
    assert none["reason"] == "stuck" and move_base["reason"] == "goal"
    assert move_base["navigator"] == "move-base"
    assert move_base["replans"] == move_base["TS"] - 1 and move_base["recovery_kinds"] == {}
    back = read_rows_csv(write_rows_csv(rows, tmp_path / "episodes.csv"))
    assert [r["replans"] for r in back] == [0, move_base["replans"]]
    with pytest.raises(NavigatorError, match="unknown navigator"):
        make_tasks([map_path], ["ros-dwa"], [0], navigator="nope")


def test_rest_session_runs_a_navigator():
    fastapi = pytest.importorskip("fastapi")  # noqa: F841
    from fastapi.testclient import TestClient

    from app.api import create_app
    from tests.conftest import TEST_TIME_LIMITS

    body = {"map": {"occupancy": np.zeros((20, 60), dtype=int).tolist(), "resolution": 0.1},
            "start": [0.5, 1.0], "goal": [5.5, 1.0], "navigator": "nav2",
            "params": {"robot_radius": 0.1, "safety_margin": 0.0, "path_clearance": 0.0}}
    with TestClient(create_app(**TEST_TIME_LIMITS)) as client:
        created = client.post("/sessions", json=body)
        assert created.status_code == 201, created.text
        info = created.json()
        assert info["navigator"] == "nav2" and info["navigation"]["recoveries"] == 0
        url = f"/sessions/{info['id']}/step"
        state = [0.5, 1.0, 0.0, 0.0, 0.0]
        # a robot that never moves fails Nav2's progress check (0.5 m in 10 s) at 10.1 s,
        # 20.2 s, 30.3 s, 40.4 s: context clear, ClearingActions, context clear (all take no
        # time), then the round robin's Spin, reported from cycle 404 (t = 40.4 s)
        steps = [client.post(url, json={"state": state}).json() for _ in range(410)]
        first = next(i for i, s in enumerate(steps) if s["recovery"] is not None)
        assert first == 404 and steps[first]["recovery"] == "spin"
        assert steps[first]["command"]["yaw_rate"] == pytest.approx(1.0)  # max_rotational_vel
        assert steps[first]["navigation"].startswith("Recovery Spin (spin) is running")
        assert client.get(f"/sessions/{info['id']}").json()["navigation"]["recoveries"] >= 1
        bad = client.post("/sessions", json={**body, "navigator": "teleport"})
        assert bad.status_code == 422
        plain = client.post("/sessions", json={**body, "navigator": None}).json()
        assert plain["navigator"] == "none" and plain["navigation"] is None


def test_viewer_status_says_which_recovery_runs():
    pytest.importorskip("viser")
    from app.viewer.frame import explain_text, status_text
    from app.viewer.settings import ViewSettings
    from app.viewer.state import Playground

    base = stalled_map()
    grid = GridMap(base.occupancy, base.resolution, name="pocket", start=(3.2, 3.0, 0.0),
                   goal=(7.0, 3.0))
    pg = Playground(grid, "dwa")
    pg.set_navigator("nav2")
    assert pg.main.navigator.config.name == "nav2"
    seen = None
    for _ in range(600):
        pg.step()
        navigator = pg.main.navigator
        if navigator.active is not None:
            seen = status_text(pg, None)
            break
    assert seen is not None and "Recovery Spin (spin) is running, triggered by progress" in seen
    decision = pg.main.decision()
    assert decision.status == "recovery"
    text = explain_text(9, decision, pg.planner.params, pg.main.state, ViewSettings(), None)
    assert "A recovery behaviour of the navigator drives the robot" in text
    with pytest.raises(NavigatorError):
        pg.set_navigator("teleport")
    assert pg.navigator == "nav2"
