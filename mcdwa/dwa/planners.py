"""A planner: validated parameters plus a preset's term list, and the one planning cycle.

:meth:`Controller.plan` is the loop every variant shares: window -> sample ->
rollout -> cycle -> prepare terms -> constraint margins -> terms -> normalise/weight ->
choose; :meth:`Controller.debrief` then tells the terms what was executed. What
differs between classic DWA, E-DWA, Fuzzy-DWA, Pred-DWA, MC-DWA and a user's variant
is data: a :class:`~mcdwa.dwa.presets.Preset` (terms, weights, options, parameters,
weight rule), built with :func:`make_planner`.

A :class:`Planner` is an immutable value (safe to share between threads and
requests); its :meth:`Planner.step` plans one cycle with fresh term instances, so it
has no memory. A :class:`Controller` (``planner.controller()``) owns the term
instances of one robot's run and keeps their state from cycle to cycle: the
simulator, the REST sessions and the viewer drive one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa.astar import astar
from mcdwa.dwa.constraints import CONSTRAINTS, admissibility, checked_margin, fallback_command
from mcdwa.dwa.evaluate import Cycle, Decision, PathMemo, as_obstacle_array, choose, weigh
from mcdwa.dwa.params import ParameterError, Params
from mcdwa.dwa.presets import (
    BENCH_PLANNERS,
    PAPER_PLANNERS,
    PRESETS,
    SHIPPED_PRESETS,
    WEIGHT_RULES,
    Preset,
    PresetError,
    TermUse,
    is_preset_file,
    load_preset,
)
from mcdwa.dwa.registry import TERMS, Term, TermProtocol, get_term
from mcdwa.dwa.robots import ROBOTS, RobotProfile, load_robot
from mcdwa.dwa.space import PARAMETERS
from mcdwa.dwa.window import dynamic_window, rollout, sample_controls
from mcdwa.frozen import reduce_frozen
from mcdwa.maps.grid import GridMap
from mcdwa.world import Footprint

__all__ = ["BENCH_PLANNERS", "PAPER_PLANNERS", "PLANNER_NAMES", "Controller", "Planner",
           "make_planner", "planner_names"]


def as_state(state: Any) -> np.ndarray:
    """Validate a robot state [x, y, yaw, v, yaw_rate] (a 3-vector means v = ω = 0)."""
    array = np.asarray(state, dtype=float).ravel()
    if array.size == 3:
        array = np.concatenate([array, [0.0, 0.0]])
    if array.size != 5 or not np.isfinite(array).all():
        raise ValueError(f"state must be 5 finite numbers [x, y, yaw, v, yaw_rate], got {state!r}")
    return array


def as_point(point: Any, name: str) -> np.ndarray:
    array = np.asarray(point, dtype=float).ravel()
    if array.size < 2 or array.size > 3 or not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite (x, y), got {point!r}")
    return array[:2]


def as_path(path: Any) -> np.ndarray | None:
    if path is None:
        return None
    array = np.asarray(path, dtype=float)
    if array.size == 0:
        return None
    if array.ndim != 2 or array.shape[1] != 2 or not np.isfinite(array).all():
        raise ValueError(f"path must be finite points of shape (M, 2), got shape {array.shape}")
    return array


@dataclass(frozen=True)
class Planner:
    """A DWA variant: a name, validated parameters and its term list.

    Attributes
    ----------
    name : str
    params : Params
        Robot, window, sampling and global-path parameters.
    terms : tuple of TermUse
        Term key, weight and checked options, in evaluation order.
    weight_rule : str or None
        A key of :data:`mcdwa.dwa.presets.WEIGHT_RULES` applied to the weights each cycle.
    description : str
    robot : RobotProfile or None
        The robot profile the parameters were built on (None: the Table I defaults).
    """

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    name: str
    params: Params
    terms: tuple[TermUse, ...]
    weight_rule: str | None = None
    description: str = ""
    robot: RobotProfile | None = None

    @property
    def weights(self) -> dict[str, float]:
        """Term key -> weight, in evaluation order."""
        return {use.term: use.weight for use in self.terms}

    def options(self, key: str) -> Mapping[str, Any]:
        """The options of term ``key`` in this planner."""
        for use in self.terms:
            if use.term == key:
                return use.options
        raise ParameterError(f"planner {self.name} does not use term {key!r}")

    @staticmethod
    def _term(key: str) -> Term:
        term = TERMS.get(key)
        return term if term is not None else get_term(key)

    def _term_specs(self) -> tuple[tuple[TermUse, Term, Mapping[str, Any], float], ...]:
        """(use, registered Term, checked options, span floor) of every term use, worked
        out once per planner (and again if a term was registered anew since): a fresh
        :class:`Controller` per :meth:`step` then checks no options."""
        specs = self.__dict__.get("_specs")
        if specs is None or any(TERMS.get(use.term) is not term for use, term, _, _ in specs):
            specs = tuple(
                (use, term, MappingProxyType(term.check_options(use.options)),
                 term.floor(self.params, use.options))
                for use in self.terms for term in (Planner._term(use.term),))
            object.__setattr__(self, "_specs", specs)  # a cache, not a field (frozen)
        return specs

    def _path_memo(self) -> PathMemo:
        """The :class:`mcdwa.dwa.evaluate.PathMemo` this planner's cycles share."""
        memo = self.__dict__.get("_memo")
        if memo is None:
            memo = PathMemo()
            object.__setattr__(self, "_memo", memo)  # a cache, not a field (frozen)
        return memo

    def with_params(self, **overrides: Any) -> Planner:
        """A copy with parameters, term weights or term options changed and validated.

        A key is a :class:`Params` field (``v_max``), a term key (its weight; a term
        the planner does not use yet is added with its default options), or
        ``"<term>.<option>"`` (an option; a term the planner does not use yet is added
        with weight 0, which changes no decision). ``weights`` takes a mapping of term
        key -> weight. Routed by :meth:`mcdwa.dwa.space.ParameterSpace.apply`.
        """
        return PARAMETERS.apply(self, overrides)

    def value(self, name: str) -> Any:
        """Current value of a parameter field, a term weight (0 when the term is unused) or a
        ``"<term>.<option>"`` (its default when the term is unused); see
        :meth:`mcdwa.dwa.space.ParameterSpace.get`."""
        return PARAMETERS.get(self, name)

    def to_preset(self, *, name: str | None = None, description: str | None = None) -> Preset:
        """This planner as a preset: its robot profile (if any), the parameters that differ
        from that profile (or from the defaults), every term."""
        defaults = Params() if self.robot is None else self.robot.base_params()
        changed = {key: value for key, value in self.params.to_dict().items()
                   if value != getattr(defaults, key)}
        robot = None
        if self.robot is not None:
            registered = ROBOTS.get(self.robot.name) == self.robot
            robot = self.robot.name if registered else (self.robot.source or None)
            if robot is None:  # a profile built in code: keep its values as parameters
                changed = {key: value for key, value in self.params.to_dict().items()
                           if value != getattr(Params(), key)}
        return Preset(name=name or self.name,
                      description=self.description if description is None else description,
                      terms=self.terms, params=MappingProxyType(changed),
                      weight_rule=self.weight_rule, robot=robot)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: name, description, every parameter, the term list, the weight rule,
        the robot profile's name (None: Table I defaults)."""
        return {"name": self.name, "description": self.description,
                "params": self.params.to_dict(),
                "terms": [{"term": u.term, "weight": u.weight, "options": dict(u.options)}
                          for u in self.terms],
                "weight_rule": self.weight_rule,
                "robot": None if self.robot is None else self.robot.name}

    @property
    def footprint(self) -> Footprint:
        """The robot's body: its profile's padded polygon, else the disc of
        ``params.robot_radius``."""
        padded = None if self.robot is None else self.robot.padded_footprint
        if padded is None:
            return Footprint.disc(self.params.robot_radius)
        return Footprint.polygon(padded)

    def path_clearance_radius(self) -> float:
        """The clearance A* keeps, m: radius + margin; for a polygon robot its inscribed
        radius + margin (navfn plans through every cell whose cost is below costmap_2d's
        INSCRIBED_INFLATED_OBSTACLE, i.e. farther than the inscribed radius from an
        obstacle; the inflation beyond it is a cost: ``path_clearance``)."""
        p = self.params
        footprint = self.footprint
        radius = p.robot_radius if footprint.is_disc else footprint.inscribed
        return radius + p.safety_margin

    def plan_path(self, grid: GridMap, start: Any, goal: Any) -> np.ndarray:
        """The global path this planner follows: A* inflated by radius + margin (a polygon:
        its inscribed radius + margin), kept ``path_clearance`` from obstacles where the
        map allows, smoothed.

        Returns
        -------
        path : ndarray of shape (M, 2), m
        """
        return astar(grid, start, goal, clearance=self.path_clearance_radius(),
                     preferred_clearance=self.params.path_clearance)

    def controller(self) -> Controller:
        """A :class:`Controller` of this planner: term instances that keep state."""
        return Controller(self)

    def step(self, state: Any, grid: GridMap, path: Any, goal: Any, *, obstacles: Any = None,
             history: Any = None) -> Decision:
        """Run one planning cycle with fresh term instances (no memory of earlier cycles).

        Parameters
        ----------
        state : array-like of shape (5,)
            [x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s).
        grid : GridMap
        path : ndarray of shape (M, 2) or None
            Global path; None disables path adherence and uses θ_goal for θ_final.
        goal : array-like of shape (2,)
        obstacles : ndarray of shape (J, 5), optional
            Moving obstacles [x, y, vx, vy, radius].
        history : ndarray of shape (H, 2), optional
            Previous [v, yaw_rate] of the robot, oldest first (for the jerk terms).

        Returns
        -------
        Decision
        """
        return Controller(self).plan(state, grid, path, goal, obstacles=obstacles,
                                     history=history)


class Controller:
    """One robot's run of a planner: the term instances and their state across cycles.

    :meth:`plan` runs a cycle (as often as wanted for the same state: nothing changes);
    :meth:`debrief` tells every term the decision whose command was executed;
    :meth:`reset` starts over (a new episode or goal). :meth:`with_planner` swaps in
    other weights or parameters and keeps the state of the terms both planners use.

    Attributes
    ----------
    planner : Planner
    terms : dict of term key -> TermProtocol, the configured instances in evaluation order
    """

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self._footprint = planner.footprint
        self.terms: dict[str, TermProtocol] = {
            use.term: term.create(options, checked=True)
            for use, term, options, _ in planner._term_specs()}

    def with_planner(self, planner: Planner) -> Controller:
        """A controller of ``planner`` that keeps this one's instances of the terms both
        use (re-configured with the new options), so their memory survives a weight change.
        A planner of another family (MPPI) gets a fresh controller of its own."""
        if not isinstance(planner, Planner):
            return planner.controller()
        new = Controller.__new__(Controller)
        new.planner, new.terms = planner, {}
        new._footprint = planner.footprint
        for use in planner.terms:
            term = self.terms.get(use.term)
            if term is None:
                term = Planner._term(use.term).create(use.options)
            else:
                term.configure(MappingProxyType(Planner._term(use.term).check_options(
                    use.options)))
            new.terms[use.term] = term
        return new

    def reset(self) -> None:
        for term in self.terms.values():
            term.reset()

    def state(self) -> dict[str, dict[str, Any]]:
        """Every term's memory as JSON-able data, term key -> state (empty ones left out)."""
        return {key: state for key, term in self.terms.items() if (state := term.state())}

    def restore(self, states: Mapping[str, Mapping[str, Any]]) -> None:
        """Take back :meth:`state` (keys of terms this planner does not use are ignored)."""
        for key, state in states.items():
            if key in self.terms:
                self.terms[key].restore(state)

    def debrief(self, decision: Decision) -> None:
        """Tell every term the decision that was executed (DWB's debrief)."""
        for term in self.terms.values():
            term.debrief(decision)

    def plan(self, state: Any, grid: GridMap, path: Any, goal: Any, *, obstacles: Any = None,
             history: Any = None) -> Decision:
        """One planning cycle; the arguments are those of :meth:`Planner.step`."""
        planner, params = self.planner, self.planner.params
        state = as_state(state)
        goal = as_point(goal, "goal")
        path = as_path(path)
        obstacles = as_obstacle_array(obstacles)
        history = np.zeros((0, 2)) if history is None else np.asarray(history, float).reshape(-1, 2)

        window = dynamic_window(state, params)
        controls = sample_controls(window, params)
        ramp = ((params.accel_max, params.yaw_accel_max)
                if params.rollout_model == "ramp" else None)
        rollouts = rollout(state, controls, dt=params.dt, steps=params.steps, accel_limits=ramp)
        count = len(controls)
        cycle = Cycle(state=state, goal=goal, params=params, rollouts=rollouts,
                      controls=controls, grid=grid, path=path, obstacles=obstacles,
                      velocity_history=history, footprint=self._footprint,
                      memo=planner._path_memo())
        for term in self.terms.values():
            term.prepare(cycle)
        margins = {key: constraint.evaluate(cycle) for key, constraint in CONSTRAINTS.items()}
        for key, term in self.terms.items():
            if callable(getattr(term, "margin", None)):
                margins[key] = checked_margin(key, term.margin(rollouts, cycle), count)
        admissible, rejected_by = admissibility(margins)

        weights = planner.weights
        if planner.weight_rule is not None:
            weights = WEIGHT_RULES[planner.weight_rule](cycle, weights)
        raw, floors = {}, {}
        for use, spec, _, floor in planner._term_specs():
            raw[use.term] = spec.checked(self.terms[use.term].score(rollouts, cycle), count)
            floors[use.term] = floor
        normalised, weighted, total = weigh(raw, admissible, params.normalization, floors,
                                            weights)
        best, runner_up = choose(total, admissible)
        if best >= 0:
            command, status = rollouts[best, 1, 3:5].copy(), "ok"
        else:
            command, status = fallback_command(cycle, margins, CONSTRAINTS), "no_admissible"
        return Decision(
            planner=planner.name, controls=controls, rollouts=rollouts, raw=raw,
            normalised=normalised, weighted=weighted, weights=weights, total=total,
            constraints={key: margin >= 0 for key, margin in margins.items()},
            admissible=admissible, rejected_by=rejected_by, best=best, runner_up=runner_up,
            command=command, status=status, window=window, local_path=cycle.local_path,
            path_heading=cycle.path_heading_for(self._heading_mode()), margins=margins,
            state=state)

    def _heading_mode(self) -> str:
        """How θ_final is read for the Decision: dual_heading's option, else literally."""
        for use in self.planner.terms:
            if "path_heading" in use.options:
                return use.options["path_heading"]
        return "global_final"


PLANNER_NAMES = SHIPPED_PRESETS  # the shipped presets


def planner_names() -> tuple[str, ...]:
    """Every registered preset name: the DWA family's (the shipped ones first), then the
    MPPI family's (:data:`mcdwa.mppi.planner.MPPI_PRESETS`); :func:`make_planner` builds
    any of them."""
    from mcdwa.mppi.planner import MPPI_PRESETS  # the MPPI family (imports this module)

    return (*PRESETS, *MPPI_PRESETS)


def resolve_preset(planner: str | os.PathLike | Preset | Mapping[str, Any]) -> Preset:
    """A preset from a registered name, a preset YAML path, a Preset or a preset mapping."""
    if isinstance(planner, Preset):
        return planner
    if isinstance(planner, Mapping):
        return Preset.from_dict(planner, source="inline preset")
    if isinstance(planner, os.PathLike) or (isinstance(planner, str)
                                            and planner not in PRESETS
                                            and is_preset_file(planner)):
        return load_preset(Path(planner))
    if isinstance(planner, str) and planner in PRESETS:
        return PRESETS[planner]
    raise PresetError(f"unknown planner {planner!r}; known: {', '.join(PRESETS)}, "
                      "or a preset file path ending in .yaml")


def make_planner(planner: str | os.PathLike | Preset | Mapping[str, Any] = "mc-dwa", *,
                 robot: str | os.PathLike | RobotProfile | Mapping[str, Any] | None = None,
                 **overrides: Any) -> Planner:
    """Build a planner from a preset name, a preset YAML file, a Preset or a preset mapping.

    ``robot`` is a robot profile (name, YAML file, :class:`RobotProfile` or mapping); None
    takes the preset's ``robot``, and without one the Table I defaults. The parameters are
    built in layers, each over the one before: ``Params()`` defaults, the profile's fields,
    the preset's ``params``, then ``overrides``.

    ``overrides`` are parameter field names (``v_max=1.0``), term keys (``path_adherence=2.0``
    sets that weight) or ``"<term>.<option>"`` names (passed as ``**{"goal_attraction.alpha":
    0.8}``); unknown names and out-of-range values raise :class:`ParameterError`
    (:data:`mcdwa.dwa.space.PARAMETERS` routes them).
    """
    from mcdwa.mppi.planner import is_mppi_preset, make_mppi_planner  # the MPPI family

    if is_mppi_preset(planner):  # a name, preset, mapping or file (mcdwa import, tune)
        return make_mppi_planner(planner, robot=robot, **overrides)
    preset = resolve_preset(planner)
    if robot is None and preset.robot is not None:
        robot = preset.robot
    profile = None if robot is None else load_robot(robot)
    base = Params() if profile is None else profile.base_params()
    params = PARAMETERS.apply_params(base, preset.params, what="params")
    built = Planner(preset.name, params, preset.terms, preset.weight_rule, preset.description,
                    robot=profile)
    return built.with_params(**overrides) if overrides else built
