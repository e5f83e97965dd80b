"""Episode simulator: plan, execute each command for Δt, move obstacles, check, repeat.

The robot follows the same unicycle model as the rollouts (one Euler step per
period, so the executed motion within a period is a straight segment). Each
period is checked for collision by sub-sampling the robot's and every moving
obstacle's motion at a quarter of min(resolution, robot radius), so a fast
robot cannot tunnel through a thin wall. On a collision the episode ends at
the last sub-sample that was still free: it never ends inside an obstacle.

An episode ends on: ``goal`` (within ``goal_tolerance`` of the goal),
``collision``, ``stuck`` (the robot's net displacement over the last
``stuck_steps`` cycles is below ``stuck_distance`` m) or ``max_steps``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mcdwa.dwa.evaluate import Decision
from mcdwa.dwa.planners import Planner, as_point, as_state
from mcdwa.experiments.metrics import mean_jerk, min_edge_clearance, path_curvature
from mcdwa.geometry import path_length
from mcdwa.maps.grid import GridMap
from mcdwa.maps.obstacles import MovingObstacle, obstacle_states

GOAL_TOLERANCE = 0.3  # m
STUCK_STEPS = 100  # cycles (10 s at Δt = 0.1 s)
STUCK_DISTANCE = 0.5  # m
MAX_EPISODE_STEPS = 20_000


@dataclass
class Episode:
    """One simulated run.

    Attributes
    ----------
    states : ndarray of shape (T+1, 5), [x, y, yaw, v, yaw_rate] after each cycle
    commands : ndarray of shape (T, 2)
    obstacle_positions : ndarray of shape (T+1, J, 2)
    obstacle_radii : ndarray of shape (J,)
    path : ndarray of shape (M, 2), the global path given to the planner
    reason : "goal", "collision", "stuck" or "max_steps"
    planning_times : ndarray of shape (T,), seconds per cycle
    no_admissible_steps : int, cycles where no candidate was admissible
    metrics : dict, see :mod:`mcdwa.experiments.metrics`
    """

    map_name: str
    planner: str
    seed: int | None
    goal: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    obstacle_positions: np.ndarray
    obstacle_radii: np.ndarray
    path: np.ndarray
    reason: str
    planning_times: np.ndarray
    no_admissible_steps: int
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.reason == "goal"

    @property
    def collided(self) -> bool:
        return self.reason == "collision"

    def to_dict(self, *, include_trajectory: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {"map": self.map_name, "planner": self.planner, "seed": self.seed,
                               "reason": self.reason, "metrics": dict(self.metrics)}
        if include_trajectory:
            out.update(states=self.states.tolist(), commands=self.commands.tolist(),
                       path=self.path.tolist(), goal=self.goal.tolist(),
                       obstacle_positions=self.obstacle_positions.tolist(),
                       obstacle_radii=self.obstacle_radii.tolist())
        return out


def episode_metrics(episode: Episode, grid: GridMap, robot_radius: float, dt: float) -> dict:
    """Table II's metrics plus success, reason, jerk and planning time (see metrics)."""
    positions = episode.states[:, :2]
    msd = 0.0 if episode.collided else min_edge_clearance(
        positions, grid, robot_radius, episode.obstacle_positions, episode.obstacle_radii)
    times = episode.planning_times
    return {
        "success": episode.success,
        "collided": episode.collided,
        "reason": episode.reason,
        "TS": int(len(episode.commands)),
        "PL": path_length(positions),
        "MSD": msd,
        "PC": path_curvature(positions),
        "jerk_linear": mean_jerk(episode.states[:, 3], dt),
        "jerk_angular": mean_jerk(episode.states[:, 4], dt),
        "planning_ms": float(times.mean() * 1e3) if len(times) else 0.0,
        "final_goal_distance": float(np.hypot(*(positions[-1] - episode.goal))),
        "no_admissible_steps": episode.no_admissible_steps,
    }


def _seeded_obstacles(obstacles: tuple[MovingObstacle, ...],
                      seed: int | None) -> tuple[MovingObstacle, ...]:
    """With a seed, every obstacle's starting phase is shifted by a reproducible random amount."""
    if seed is None or not obstacles:
        return tuple(obstacles)
    shifts = np.random.default_rng(seed).uniform(0.0, 1.0, len(obstacles))
    return tuple(replace(o, phase=float((o.phase + s) % 1.0)) for o, s in zip(obstacles, shifts,
                                                                             strict=True))


def _first_contact(grid: GridMap, start: np.ndarray, end: np.ndarray, robot_radius: float,
                   obstacles_from: np.ndarray, obstacles_to: np.ndarray,
                   radii: np.ndarray) -> tuple[int, np.ndarray]:
    """Sub-sample one period's motion; index of the first colliding sub-sample (-1 if none).

    A sub-sample collides when ``grid.clearance_at`` (the exact distance to the nearest
    blocked square or the map edge, the function the planner reads too) is below the
    robot radius, or a moving obstacle's disc overlaps the robot's. The planner only
    admits a first period whose whole segment it has proved clear (1-Lipschitz bound,
    :func:`mcdwa.dwa.window.constraint_masks`), so on a static map an admissible command
    never collides here.

    Returns the sub-sampled robot positions too, ndarray of shape (S, 2).
    """
    spacing = 0.25 * min(grid.resolution, robot_radius)
    robot_move = float(np.hypot(*(end - start)))
    obstacle_move = float(np.hypot(*(obstacles_to - obstacles_from).T).max()) if len(radii) else 0
    count = max(2, math.ceil(max(robot_move, obstacle_move) / spacing) + 1)
    fraction = np.linspace(0.0, 1.0, count)[:, None]
    points = start + fraction * (end - start)  # (S, 2)
    hit = grid.clearance_at(points) < robot_radius
    if len(radii):
        motion = (obstacles_to - obstacles_from)[None]  # (1, J, 2)
        centres = obstacles_from[None] + fraction[:, :, None] * motion
        gap = points[:, None, :] - centres  # (S, J, 2)
        hit |= (np.hypot(gap[..., 0], gap[..., 1]) < robot_radius + radii[None]).any(axis=1)
    return (int(np.argmax(hit)) if hit.any() else -1), points


def advance(grid: GridMap, state: np.ndarray, command: np.ndarray, dt: float,
            robot_radius: float, obstacles_from: np.ndarray, obstacles_to: np.ndarray,
            radii: np.ndarray) -> tuple[np.ndarray, bool, np.ndarray]:
    """Execute ``command`` for one period: the rollout model's first step, checked for contact.

    Parameters
    ----------
    state : ndarray of shape (5,), [x, y, yaw, v, yaw_rate]
    command : ndarray of shape (2,), [v, yaw_rate]
    obstacles_from, obstacles_to : ndarray of shape (J, 2)
        Moving-obstacle centres at the start and the end of the period, m.
    radii : ndarray of shape (J,)

    Returns
    -------
    new_state : ndarray of shape (5,)
        On contact, the last collision-free sub-sample of the motion.
    collided : bool
    swept : ndarray of shape (S, 2), the sub-sampled positions of the period
    """
    v, yaw_rate = float(command[0]), float(command[1])
    new_state = np.array([state[0] + v * math.cos(state[2]) * dt,
                          state[1] + v * math.sin(state[2]) * dt,
                          state[2] + yaw_rate * dt, v, yaw_rate])
    contact, swept = _first_contact(grid, state[:2], new_state[:2], robot_radius,
                                    obstacles_from, obstacles_to, radii)
    if contact >= 0:
        new_state[:2] = swept[max(contact - 1, 0)]
    return new_state, contact >= 0, swept


def episode_end(states: list[np.ndarray], swept: np.ndarray, goal: np.ndarray, *,
                goal_tolerance: float = GOAL_TOLERANCE, stuck_steps: int = STUCK_STEPS,
                stuck_distance: float = STUCK_DISTANCE) -> str | None:
    """"goal", "stuck" or None (still running) after a collision-free period.

    Parameters
    ----------
    states : list of ndarray of shape (5,), the episode so far, newest last
    swept : ndarray of shape (S, 2), the last period's sub-sampled positions
    goal : ndarray of shape (2,)
    """
    if np.hypot(swept[:, 0] - goal[0], swept[:, 1] - goal[1]).min() <= goal_tolerance:
        return "goal"
    if (len(states) > stuck_steps
            and np.hypot(*(states[-1][:2] - states[-1 - stuck_steps][:2])) < stuck_distance):
        return "stuck"
    return None


def simulate(grid: GridMap, start: Any, goal: Any, planner: Planner, *, max_steps: int = 500,
             obstacles: tuple[MovingObstacle, ...] | None = None, seed: int | None = None,
             path: np.ndarray | None = None, goal_tolerance: float = GOAL_TOLERANCE,
             stuck_steps: int = STUCK_STEPS, stuck_distance: float = STUCK_DISTANCE,
             on_step: Callable[[int, np.ndarray, Decision], None] | None = None) -> Episode:
    """Run one episode.

    Parameters
    ----------
    grid : GridMap
    start : (x, y, yaw) or (x, y, yaw, v, yaw_rate)
    goal : (x, y)
    planner : Planner
    max_steps : int
        Step limit (Table I: 500).
    obstacles : tuple of MovingObstacle, optional
        Defaults to the map's own ``grid.moving_obstacles``.
    seed : int, optional
        Shifts each moving obstacle's starting phase reproducibly; None keeps them.
    path : ndarray of shape (M, 2), optional
        Global path; planned with A* (inflated by radius + margin, smoothed) if absent.
    on_step : callable(step, state, decision), optional
        Called after each planning cycle (for viewers and debugging).

    Returns
    -------
    Episode
        Same inputs and seed -> identical episode (planning times aside).
    """
    if isinstance(max_steps, bool) or not 1 <= int(max_steps) <= MAX_EPISODE_STEPS:
        raise ValueError(f"max_steps = {max_steps!r} is outside [1, {MAX_EPISODE_STEPS}]")
    if not (math.isfinite(goal_tolerance) and 0.0 < goal_tolerance <= 100.0):
        raise ValueError(f"goal_tolerance = {goal_tolerance!r} m is outside (0, 100]")
    params = planner.params
    state = as_state(start)
    goal = as_point(goal, "goal")
    for name, point in (("start", state[:2]), ("goal", goal)):
        if not grid.in_bounds(point):
            raise ValueError(f"{name} {tuple(point)} is outside the map {grid.bounds}")
    if grid.clearance_at(state[:2]) < params.robot_radius:
        raise ValueError(f"start {tuple(state[:2])} is in collision: the robot disc of radius "
                         f"{params.robot_radius} m overlaps an obstacle")
    if path is None:
        path = planner.plan_path(grid, state[:2], goal)
    path = np.asarray(path, dtype=float)
    obstacles = _seeded_obstacles(grid.moving_obstacles if obstacles is None else obstacles, seed)
    dt = params.dt

    states, commands, planning_times = [state.copy()], [], []
    positions0, _, radii = obstacle_states(obstacles, 0.0)
    obstacle_track = [positions0]
    no_admissible = 0
    reason = "max_steps"
    for step in range(int(max_steps)):
        t = step * dt
        positions, velocities, _ = obstacle_states(obstacles, t)
        obstacle_array = np.concatenate([positions, velocities, radii[:, None]], axis=1)
        history = np.array(states[-3:-1])[:, 3:5] if len(states) > 1 else None
        began = time.perf_counter()
        decision = planner.step(state, grid, path, goal, obstacles=obstacle_array, history=history)
        planning_times.append(time.perf_counter() - began)
        no_admissible += decision.status != "ok"
        if on_step is not None:
            on_step(step, state, decision)
        next_positions, _, _ = obstacle_states(obstacles, t + dt)
        state, collided, swept = advance(grid, state, decision.command, dt, params.robot_radius,
                                         positions, next_positions, radii)
        commands.append(decision.command.copy())
        states.append(state)
        obstacle_track.append(next_positions)
        end = "collision" if collided else episode_end(
            states, swept, goal, goal_tolerance=goal_tolerance, stuck_steps=stuck_steps,
            stuck_distance=stuck_distance)
        if end is not None:
            reason = end
            break

    episode = Episode(
        map_name=grid.name, planner=planner.name, seed=seed, goal=goal,
        states=np.array(states), commands=np.array(commands).reshape(-1, 2),
        obstacle_positions=np.array(obstacle_track).reshape(len(states), len(radii), 2),
        obstacle_radii=radii, path=path, reason=reason,
        planning_times=np.array(planning_times), no_admissible_steps=no_admissible)
    episode.metrics = episode_metrics(episode, grid, params.robot_radius, dt)
    return episode
