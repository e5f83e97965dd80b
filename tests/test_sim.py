"""Simulator: tunnelling-free collision, determinism, end conditions, metrics wiring."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcdwa import GridMap, MovingObstacle, load_map, make_planner, simulate
from mcdwa.experiments.sim import Simulation, StartGoalError, _first_contact


def open_map(size_cells: int = 200, resolution: float = 0.1) -> GridMap:
    return GridMap.from_array(np.zeros((size_cells, size_cells), dtype=bool), resolution)


def test_first_contact_catches_a_thin_wall_between_two_free_end_points():
    # A 1-cell (0.1 m) wall at x in [5.0, 5.1]; a 0.1 m robot jumps from x = 4.5 to x = 5.6.
    # Both end points are 0.4-0.5 m from the wall, i.e. free for r = 0.1, so a check of the end
    # pose alone would miss the crossing; sub-sampling at 0.025 m must find it.
    blocked = np.zeros((100, 100), dtype=bool)
    blocked[:, 50] = True
    grid = GridMap.from_array(blocked, 0.1)
    start, end = np.array([4.5, 5.0]), np.array([5.6, 5.0])
    assert grid.clearance_at(start) > 0.1 and grid.clearance_at(end) > 0.1
    contact, points = _first_contact(grid, start, end, 0.1, np.zeros((0, 2)), np.zeros((0, 2)),
                                     np.zeros(0))
    assert contact > 0
    # the first colliding sub-sample is where the disc first reaches the wall face x = 5.0
    assert points[contact, 0] == pytest.approx(4.9, abs=0.03)
    assert grid.clearance_at(points[contact - 1]) >= 0.1


def test_first_contact_with_a_crossing_moving_obstacle():
    # Robot moves +x from (0,0) to (1,0); an obstacle (radius 0.2) moves -x from (1.5,0) to (0.5,0).
    # Relative closing speed 2 m per period: they touch (distance 0.3 = 0.1 + 0.2) at fraction
    # (1.5 - 0.3) / 2 = 0.6 of the period, though both end positions are 0.5 m apart (> 0.3).
    grid = open_map()
    start, end = np.array([5.0, 5.0]), np.array([6.0, 5.0])
    contact, points = _first_contact(grid, start, end, 0.1, np.array([[6.5, 5.0]]),
                                     np.array([[5.5, 5.0]]), np.array([0.2]))
    count = len(points)
    assert contact >= 0
    assert contact / (count - 1) == pytest.approx(0.6, abs=2.0 / (count - 1))


def test_open_map_episode_reaches_the_goal_and_metrics_are_consistent():
    grid = open_map()
    episode = simulate(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                       path=np.array([[3.0, 10.0], [13.0, 10.0]]))
    metrics = episode.metrics
    assert episode.reason == "goal" and metrics["success"]
    assert np.hypot(*(episode.states[-1, :2] - [13.0, 10.0])) <= 0.3 + 0.2
    # straight run along y = 10: PL close to the 10 m less the 0.3 m goal tolerance
    assert 9.4 <= metrics["PL"] <= 10.3
    assert metrics["TS"] == len(episode.commands) == len(episode.states) - 1
    # the closest obstacle is the map edge: y = 10 is 10 m from it, minus the robot radius
    assert metrics["MSD"] == pytest.approx(min(np.min(episode.states[:, :2]),
                                               20.0 - np.max(episode.states[:, :2])) - 0.4,
                                           abs=1e-6)


def test_same_seed_same_episode_and_seed_shifts_obstacle_phase():
    grid = open_map()
    obstacle = (MovingObstacle((8.0, 6.0), (8.0, 14.0), speed=0.5, radius=0.3),)
    runs = [simulate(grid, (3.0, 10.0, 0.0), (15.0, 10.0), make_planner("pred-dwa"),
                     path=np.array([[3.0, 10.0], [15.0, 10.0]]), obstacles=obstacle, seed=seed,
                     max_steps=150) for seed in (7, 7, 8)]
    np.testing.assert_array_equal(runs[0].states, runs[1].states)
    np.testing.assert_array_equal(runs[0].obstacle_positions, runs[1].obstacle_positions)
    assert not np.array_equal(runs[0].obstacle_positions[0], runs[2].obstacle_positions[0])


def test_stuck_and_max_steps_end_conditions():
    # A wall across the whole map between start and goal: no path; give a straight path anyway.
    blocked = np.zeros((200, 200), dtype=bool)
    blocked[:, 100:103] = True
    grid = GridMap.from_array(blocked, 0.1)
    episode = simulate(grid, (5.0, 10.0, 0.0), (15.0, 10.0), make_planner("dwa"),
                       path=np.array([[5.0, 10.0], [15.0, 10.0]]), max_steps=400)
    assert episode.reason == "stuck"
    assert not episode.collided
    assert grid.clearance_at(episode.states[-1, :2]) >= 0.4  # ended outside the wall
    short = simulate(grid, (5.0, 10.0, 0.0), (15.0, 10.0), make_planner("dwa"),
                     path=np.array([[5.0, 10.0], [15.0, 10.0]]), max_steps=5)
    assert short.reason == "max_steps" and short.metrics["TS"] == 5


@pytest.mark.parametrize("kwargs, message", [
    (dict(max_steps=0), "max_steps"),
    (dict(goal_tolerance=0.0), "goal_tolerance"),
])
def test_bad_simulate_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        simulate(open_map(), (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"), **kwargs)


def test_start_outside_or_in_collision_is_refused():
    blocked = np.zeros((100, 100), dtype=bool)
    blocked[50, 50] = True
    grid = GridMap.from_array(blocked, 0.1)
    with pytest.raises(ValueError, match="outside the map"):
        simulate(grid, (-1.0, 5.0, 0.0), (8.0, 8.0), make_planner("dwa"))
    with pytest.raises(ValueError, match="in collision"):
        simulate(grid, (5.05, 5.3, 0.0), (8.0, 8.0), make_planner("dwa"))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), planner=st.sampled_from(["dwa", "mc-dwa", "pred-dwa"]))
def test_an_episode_never_ends_inside_an_obstacle(seed, planner):
    rng = np.random.default_rng(seed)
    blocked = np.zeros((120, 120), dtype=bool)
    for _ in range(12):
        row, col = rng.integers(0, 110, 2)
        blocked[row:row + 10, col:col + 10] = True
    blocked[:20, :20] = False
    blocked[100:, 100:] = False
    grid = GridMap.from_array(blocked, 0.1)
    obstacles = (MovingObstacle((6.0, 2.0), (6.0, 10.0), speed=0.6, radius=0.3),)
    episode = simulate(grid, (1.0, 1.0, 0.7), (11.0, 11.0), make_planner(planner, v_samples=6,
                                                                         yaw_rate_samples=9),
                       path=np.array([[1.0, 1.0], [11.0, 11.0]]), obstacles=obstacles,
                       seed=seed, max_steps=120)
    final = episode.states[-1, :2]
    assert grid.clearance_at(final) >= 0.4 - 1e-9
    gap = np.hypot(*(final - episode.obstacle_positions[-1, 0]))
    # not inside the moving disc: the robot stops at its last free sub-sample (relative
    # motion <= 2 x 0.025 m per sub-sample) while the recorded obstacle position is the one
    # at the end of the period, up to 0.6 m/s x 0.1 s further on
    assert gap >= 0.4 + 0.3 - 0.05 - 0.06


# ------------------------------------------------------------------ the stepper
SMALL = {"v_samples": 5, "yaw_rate_samples": 9}  # K = 45


def moving_map() -> GridMap:
    from mcdwa.maps.bundled import resolve_map

    return load_map(resolve_map("moving_00"))


def test_stepping_a_simulation_gives_the_simulate_episode():
    grid = moving_map()
    planner = make_planner("mc-dwa", **SMALL)
    episode = simulate(grid, grid.start, grid.goal, planner, max_steps=15, seed=3)
    simulation = Simulation(grid, grid.start, grid.goal, planner, max_steps=15, seed=3)
    executed = []
    while not simulation.done:
        executed.append(simulation.step().command)
    np.testing.assert_array_equal(simulation.history.states, episode.states)
    np.testing.assert_array_equal(simulation.history.commands, episode.commands)
    np.testing.assert_array_equal(np.array(executed), episode.commands)
    np.testing.assert_array_equal(simulation.history.obstacle_positions,
                                  episode.obstacle_positions)
    stepped = simulation.episode()
    assert stepped.reason == episode.reason == "max_steps"
    for metrics in (stepped.metrics, episode.metrics):
        metrics.pop("planning_ms")
    assert stepped.metrics == episode.metrics


def test_done_and_reason_while_running_and_at_the_end():
    grid = open_map()
    simulation = Simulation(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                            path=np.array([[3.0, 10.0], [13.0, 10.0]]), max_steps=3)
    for _ in range(2):
        simulation.step()
        assert not simulation.done and simulation.reason is None
    simulation.step()
    assert simulation.done and simulation.reason == "max_steps" and simulation.steps == 3
    assert simulation.decision() is None
    with pytest.raises(ValueError, match=r"ended \(max_steps\)"):
        simulation.step()
    arrived = Simulation(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                         path=np.array([[3.0, 10.0], [13.0, 10.0]]))
    while not arrived.done:
        arrived.step()
    assert arrived.reason == "goal"


def test_metrics_of_the_run_so_far():
    grid = open_map()
    goal = np.array([13.0, 10.0])
    simulation = Simulation(grid, (3.0, 10.0, 0.0), goal, make_planner("dwa"),
                            path=np.array([[3.0, 10.0], goal]))
    for _ in range(12):
        simulation.step()
    metrics = simulation.metrics()
    positions = simulation.history.states[:, :2]
    assert metrics["reason"] == "running" and not metrics["success"]
    assert metrics["TS"] == 12 and len(positions) == 13
    # PL = sum of the executed segment lengths; the goal distance from the last position
    assert metrics["PL"] == pytest.approx(np.hypot(*np.diff(positions, axis=0).T).sum())
    assert metrics["final_goal_distance"] == pytest.approx(np.hypot(*(positions[-1] - goal)))
    assert set(metrics) == set(simulate(grid, (3.0, 10.0, 0.0), goal, make_planner("dwa"),
                                        path=np.array([[3.0, 10.0], goal]),
                                        max_steps=1).metrics)


def test_a_new_planner_takes_effect_at_the_next_cycle():
    grid = moving_map()
    simulation = Simulation(grid, grid.start, grid.goal, make_planner("mc-dwa", **SMALL))
    simulation.step()
    assert simulation.decision().weights["path_adherence"] != 3.0
    heavier = make_planner("mc-dwa", path_adherence=3.0, **SMALL)
    state, history = simulation.state.copy(), simulation.planner_history
    expected = heavier.step(state, grid, simulation.path, simulation.goal,
                            obstacles=simulation.obstacle_array(), history=history)
    simulation.planner = heavier
    executed = simulation.step()
    assert executed.weights["path_adherence"] == 3.0
    np.testing.assert_array_equal(executed.command, expected.command)
    np.testing.assert_array_equal(simulation.history.commands[-1], expected.command)


def test_a_new_time_step_keeps_the_clock_running():
    grid = open_map()
    simulation = Simulation(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                            path=np.array([[3.0, 10.0], [13.0, 10.0]]), start_time=1.0)
    simulation.step()
    simulation.step()
    assert simulation.time == pytest.approx(1.0 + 2 * 0.1)
    simulation.planner = make_planner("dwa", dt=0.2)
    simulation.step()
    assert simulation.time == pytest.approx(1.2 + 0.2)


@pytest.mark.parametrize("start, goal, field, code", [
    ((-1.0, 5.0, 0.0), (8.0, 8.0), "start", "out_of_map"),
    ((5.05, 5.3, 0.0), (8.0, 8.0), "start", "in_obstacle"),
    ((5.0, 5.0, 0.0, 1.0), (8.0, 8.0), "start", "invalid"),
    ((2.0, 2.0, 0.0), (8.0, 12.0), "goal", "out_of_map"),
    ((2.0, 2.0, 0.0), (5.05, 5.2), "goal", "in_obstacle"),
    ((2.0, 2.0, 0.0), (float("nan"), 5.0), "goal", "invalid"),
    ((2.0, 2.0, 0.0), None, "goal", "missing"),
])
def test_a_bad_start_or_goal_names_its_field(start, goal, field, code):
    blocked = np.zeros((100, 100), dtype=bool)
    blocked[50, 50] = True  # the cell [5.0, 5.1) x [5.0, 5.1)
    grid = GridMap.from_array(blocked, 0.1)  # 10 m x 10 m, no start or goal of its own
    with pytest.raises(StartGoalError) as raised:
        Simulation(grid, start, goal, make_planner("dwa"))
    assert (raised.value.field, raised.value.code) == (field, code)
    assert str(raised.value).startswith(field)


def test_rewind_replays_the_same_cycles():
    """Rewound to cycle 6 of 14, the simulation plans and executes cycles 6.. exactly as the
    first time (state, history, obstacles and clock restored), counters cut to 6."""
    grid = moving_map()
    planner = make_planner("mc-dwa", **SMALL)
    simulation = Simulation(grid, grid.start, grid.goal, planner, max_steps=14, seed=2)
    first = [simulation.step() for _ in range(14)]
    assert simulation.done and simulation.reason == "max_steps"
    history = simulation.history
    times = simulation.planning_times[:6]
    simulation.rewind(6)
    assert not simulation.done and simulation.steps == 6
    np.testing.assert_array_equal(simulation.state, history.states[6])
    assert simulation.time == pytest.approx(6 * planner.params.dt)
    assert simulation.planning_times == times
    assert simulation.no_admissible_steps == sum(d.status != "ok" for d in first[:6])
    again = [simulation.step() for _ in range(8)]
    for old, new in zip(first[6:], again, strict=True):
        np.testing.assert_array_equal(new.total, old.total)
        np.testing.assert_array_equal(new.rollouts, old.rollouts)
    np.testing.assert_array_equal(simulation.history.states, history.states)
    np.testing.assert_array_equal(simulation.history.obstacle_positions,
                                  history.obstacle_positions)
    assert simulation.reason == "max_steps"


def test_rewind_restores_the_goal_and_clock_of_that_cycle():
    grid = open_map()
    path = np.array([[3.0, 10.0], [13.0, 10.0]])
    simulation = Simulation(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                            path=path, start_time=1.0)
    for _ in range(3):
        simulation.step()
    simulation.set_goal((13.0, 12.0), np.array([[3.5, 10.0], [13.0, 12.0]]))
    simulation.planner = make_planner("dwa", dt=0.2)  # the clock now counts 0.2 s a cycle
    for _ in range(2):
        simulation.step()
    assert simulation.time == pytest.approx(1.0 + 3 * 0.1 + 2 * 0.2)
    simulation.rewind(4)  # after the goal change, with dt = 0.2 s since cycle 3
    np.testing.assert_array_equal(simulation.goal, [13.0, 12.0])
    assert simulation.time == pytest.approx(1.0 + 3 * 0.1 + 0.2)
    simulation.rewind(2)  # before it: the first goal and path, the clock at 1.2 s
    np.testing.assert_array_equal(simulation.goal, [13.0, 10.0])
    np.testing.assert_array_equal(simulation.path, path)
    assert simulation.time == pytest.approx(1.0 + 2 * 0.1)
    simulation.step()  # now with dt = 0.2 s
    assert simulation.time == pytest.approx(1.2 + 0.2)
    simulation.rewind(0)
    assert simulation.steps == 0 and simulation.time == 1.0
    assert len(simulation.history.states) == 1


@pytest.mark.parametrize("steps", [-1, 4, 1.5, True, "2"])
def test_rewind_out_of_range_is_refused(steps):
    grid = open_map()
    simulation = Simulation(grid, (3.0, 10.0, 0.0), (13.0, 10.0), make_planner("dwa"),
                            path=np.array([[3.0, 10.0], [13.0, 10.0]]))
    for _ in range(3):
        simulation.step()
    with pytest.raises(ValueError, match=r"rewind to a cycle in \[0, 3\]"):
        simulation.rewind(steps)
    assert simulation.steps == 3
