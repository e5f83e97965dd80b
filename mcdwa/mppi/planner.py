"""The MPPI planner family: the outward interface of :class:`mcdwa.dwa.planners.Planner`.

:class:`MPPIPlanner` is an immutable value like a DWA planner (``name``, ``params``,
``terms``, ``weights``, ``with_params``, ``plan_path``, ``step``, ``controller()``,
``to_preset``, ``to_dict``), so the simulator, the bench, REST and the viewer can drive
it. :class:`MPPIController` keeps what MPPI carries from cycle to cycle: the warm-start
sequence, the Savitzky–Golay control history and the noise generator's cycle count.
:meth:`MPPIController.plan` changes none of it (it may be called again for the same state);
:meth:`MPPIController.debrief` commits the executed cycle (the sequence shifted by one).

How a cycle maps onto a :class:`~mcdwa.dwa.evaluate.Decision` (:class:`MPPIDecision`):
``controls`` are the samples' first controls, ``rollouts`` their trajectories,
``raw[critic]`` Nav2's term before the weight, ``normalised`` the same (MPPI does not
normalise), ``weighted[critic]`` the critic's cost (w · term)^p, ``total`` the sample's
whole cost (critics + control cost; lower is better, ``objective == "cost"``),
``softmax`` its weight in the mean, ``best`` the sample of largest weight, ``command``
the first control of the new sequence and ``optimal_trajectory`` its rollout. MPPI has no
admissibility mask: ``admissible`` is all True, ``rejected_by`` all "", and ``margins`` /
``constraints`` are empty (the limits are costs: ``mppi_constraint``, ``mppi_cost``).
``status`` is "ok", or "no_valid_control" when every sample collides after Nav2's soft
resets (the command then brakes at the acceleration limits).
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from mcdwa.astar import astar
from mcdwa.dwa.evaluate import Cycle, Decision, as_obstacle_array
from mcdwa.dwa.params import ParameterError, Params, check_weight
from mcdwa.dwa.planners import as_path, as_point, as_state
from mcdwa.dwa.presets import PresetError, TermUse
from mcdwa.dwa.registry import TERMS, get_term, split_option_key
from mcdwa.dwa.robots import OPTIONAL_FIELDS, ROBOT_FIELDS, ROBOTS, RobotProfile, load_robot
from mcdwa.dwa.window import Window
from mcdwa.frozen import reduce_frozen
from mcdwa.maps.grid import GridMap
from mcdwa.motion import UNICYCLE
from mcdwa.mppi import critics as _critics
from mcdwa.mppi.optimizer import (
    MPPISettings,
    control_cost,
    noise,
    shift,
    update_sequence,
)
from mcdwa.world import Footprint

__all__ = ["MPPI_PRESETS", "MPPIController", "MPPIDecision", "MPPIPlanner", "MPPIPreset",
           "make_mppi_planner"]

PRESET_KEYS = ("name", "description", "family", "params", "mppi", "terms", "robot")
OPTIMIZER_STATE = "optimizer"  # the key of the warm start in MPPIController.state()


@dataclass
class MPPIDecision(Decision):
    """A :class:`Decision` plus what only MPPI has (see the module docstring).

    Attributes
    ----------
    sequences : ndarray of shape (K, T, 2), every sample's (clamped) control sequence
    softmax : ndarray of shape (K,), the samples' weights in the mean (sum 1)
    control_costs : ndarray of shape (K,), γ/σ² Σ u·(cv − u)
    sequence : ndarray of shape (T, 2), the new optimal sequence (command = sequence[0])
    optimal_trajectory : ndarray of shape (T+1, 5), its rollout
    warm_start : ndarray of shape (T, 2), the sequence this cycle started from
    next_warm_start : ndarray of shape (T, 2), ``sequence`` shifted, for the next cycle
    control_history : ndarray of shape (4, 2), the SG history after this cycle
    objective : "cost": ``weighted`` and ``total`` are costs, lower is better
    noise_std : ndarray of shape (2,), the sampling noise's σ [vx_std, wz_std]
    collided : ndarray of shape (K,), bool: a Cost or Obstacles critic found the sample in
        collision (charged its collision_cost); all False without those critics
    temperature : float, the softmax temperature λ
    powers : dict of critic key -> int, each critic's cost_power (its cost is
        ``(weights[key] * raw[key]) ** powers[key]``)
    base_sequence : ndarray of shape (T, 2), the mean u the last iteration sampled around
        (``sequences`` = u + noise, clamped; ``control_costs`` are relative to it)
    base_history : ndarray of shape (4, 2), the SG history before the last iteration
    limits : (v_min, v_max, w_min, w_max), accel_limits : (a_min, a_max, α_min, α_max),
    model_dt : float, s: what :func:`~mcdwa.mppi.optimizer.update_sequence` was given, so
        that :meth:`rescore` redoes the last iteration's update exactly
    """

    sequences: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    softmax: np.ndarray = field(default_factory=lambda: np.zeros(0))
    control_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sequence: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    optimal_trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    warm_start: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    next_warm_start: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    control_history: np.ndarray = field(default_factory=lambda: np.zeros((4, 2)))
    objective: str = "cost"
    cycle_index: int = 0
    noise_std: np.ndarray = field(default_factory=lambda: np.zeros(2))
    temperature: float = 0.0
    collided: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    powers: dict[str, int] = field(default_factory=dict)
    base_sequence: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    base_history: np.ndarray = field(default_factory=lambda: np.zeros((4, 2)))
    limits: tuple = ()
    accel_limits: tuple = ()
    model_dt: float = 0.0

    def rescore(self, weights: Mapping[str, float]) -> MPPIDecision:
        """The same samples re-weighted: the last iteration's update redone with other
        critic weights (see :func:`mcdwa.dwa.rescore.rescore`, which calls this).

        The samples' controls, rollouts, raw critic terms and control costs are kept;
        each critic's cost becomes ``(weights[key] * raw[key]) ** powers[key]``, ``total``
        their sum plus the control cost, and :func:`~mcdwa.mppi.optimizer.update_sequence`
        gives the new softmax weights, sequence and SG history from ``base_history``, as
        the optimizer would from these samples. ``best`` / ``runner_up`` are the two
        largest weights (the cheapest samples), ``command`` the new sequence's first
        control, except after "no_valid_control" (the braking command, which no weight
        changes). The earlier iterations of a cycle (``iteration_count`` > 1) are not
        redone: their samples were not kept.

        Parameters
        ----------
        weights : mapping of critic key -> float, all of the decision's critics
        """
        weighted = {key: critic_cost(weights[key], self.raw[key], self.powers[key])
                    for key in self.raw}
        total = np.sum(list(weighted.values()), axis=0) + self.control_costs
        softmax, sequence, history = update_sequence(
            total, self.sequences, self.base_history, self.state[3:5], self.limits,
            self.model_dt, self.accel_limits, self.temperature)
        order = np.argsort(-softmax, kind="stable")
        steps = sequence.shape[0]
        optimal = np.ascontiguousarray(
            UNICYCLE.propagate(self.state, sequence[None], self.model_dt, steps)[0])
        command = sequence[0].copy() if self.status == "ok" else self.command
        return dataclasses.replace(
            self, weights=dict(weights), weighted=weighted, total=total, softmax=softmax,
            best=int(order[0]), runner_up=int(order[1]) if len(order) > 1 else -1,
            command=command, sequence=sequence, optimal_trajectory=optimal,
            next_warm_start=shift(sequence), control_history=history)

    def to_dict(self, *, include_candidates: bool = False,
                include_rollouts: bool = True) -> dict[str, Any]:
        out = super().to_dict(include_candidates=include_candidates,
                              include_rollouts=include_rollouts)
        out.update(objective=self.objective, sequence=self.sequence.tolist(),
                   warm_start=self.next_warm_start.tolist(),
                   optimal_trajectory=self.optimal_trajectory.tolist())
        if include_candidates:
            out["candidates"]["softmax"] = self.softmax.tolist()
            out["candidates"]["control_cost"] = self.control_costs.tolist()
        return out


def as_sequence(sequence: Any, steps: int, name: str = "warm_start") -> np.ndarray:
    """A control sequence checked: finite, shape (steps, 2); ValueError naming ``name``."""
    try:
        array = np.asarray(sequence, dtype=float)
    except (TypeError, ValueError):
        array = np.zeros(0)
    if array.shape != (steps, 2) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {steps} finite [v, yaw_rate] pairs, shape "
                         f"({steps}, 2); got shape {array.shape}")
    return array


# --------------------------------------------------------------------- presets
@dataclass(frozen=True)
class MPPIPreset:
    """An MPPI planner as data: name, description, Params fields, MPPI settings, critics."""

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    name: str
    description: str
    terms: tuple[TermUse, ...]
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    mppi: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    source: str = ""
    family: str = "mppi"
    robot: str | None = None  # a profile name or file; None: ``params`` hold the robot

    @property
    def weights(self) -> dict[str, float]:
        return {use.term: use.weight for use in self.terms}

    def to_dict(self) -> dict[str, Any]:
        out = {"name": self.name, "description": self.description, "family": "mppi",
               "params": dict(self.params), "mppi": dict(self.mppi),
               "terms": [use.to_dict() for use in self.terms]}
        if self.robot is not None:
            out["robot"] = self.robot
        return out

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "") -> MPPIPreset:
        """Validate; PresetError names ``source``, the key and the range."""
        where = f"{source}: " if source else "preset: "
        if not isinstance(data, Mapping):
            raise PresetError(f"{where}an MPPI preset must be a mapping")
        unknown = [str(k) for k in data if k not in PRESET_KEYS]
        if unknown:
            raise PresetError(f"{where}unknown key {unknown[0]!r}; allowed: "
                              f"{', '.join(PRESET_KEYS)}")
        if data.get("family", "mppi") != "mppi":
            raise PresetError(f"{where}family must be 'mppi'")
        robot = data.get("robot")
        if robot is not None and (not isinstance(robot, str) or not robot):
            raise PresetError(f"{where}robot must be a robot profile name or file, got "
                              f"{robot!r}")
        name = data.get("name") or (Path(source).stem if source else "")
        if not isinstance(name, str) or not name:
            raise PresetError(f"{where}name is required")
        try:
            params = dict(data.get("params") or {})
            Params().replace(**params)
            mppi = dict(data.get("mppi") or {})
            checked = MPPISettings().replace(**mppi)
            mppi = {k: getattr(checked, k) for k in mppi}
        except (ParameterError, TypeError, ValueError) as exc:
            raise PresetError(f"{where}{exc}") from None
        entries = data.get("terms")
        if not isinstance(entries, list) or not entries:
            raise PresetError(f"{where}terms must be a non-empty list")
        terms = []
        for index, entry in enumerate(entries):
            try:
                term = get_term(entry.get("term"))
                weight = check_weight(term.key, entry.get("weight", term.default_weight))
                options = term.check_options(entry.get("options"))
            except (ParameterError, AttributeError) as exc:
                raise PresetError(f"{where}terms[{index}]: {exc}") from None
            terms.append(TermUse(term.key, weight, MappingProxyType(options)))
        return cls(name, str(data.get("description") or "").strip(), tuple(terms),
                   MappingProxyType(params), MappingProxyType(mppi), source, robot=robot)


def _load_presets() -> dict[str, MPPIPreset]:
    folder = resources.files("mcdwa.mppi") / "presets"
    out = {}
    for name in ("mppi", "mppi-table-i"):
        text = (folder / f"{name}.yaml").read_text(encoding="utf-8")
        out[name] = MPPIPreset.from_dict(yaml.safe_load(text),
                                         source=f"mcdwa/mppi/presets/{name}.yaml")
    return out


MPPI_PRESETS: Mapping[str, MPPIPreset] = MappingProxyType(_load_presets())


def _preset_file_data(planner: Any) -> Any:
    """The parsed YAML of a preset file argument (None when ``planner`` is not one)."""
    if not isinstance(planner, str | os.PathLike) or not str(planner).lower().endswith(
            (".yaml", ".yml")):
        return None
    try:
        return yaml.safe_load(Path(planner).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None  # the DWA loader reports the file's problem


def is_mppi_preset(planner: Any) -> bool:
    """Whether a planner argument names an MPPI preset or is one (a mapping or a preset
    YAML file with ``family: mppi``, e.g. what ``mcdwa tune`` writes as best.yaml)."""
    if isinstance(planner, MPPIPreset):
        return True
    if isinstance(planner, str) and planner in MPPI_PRESETS:
        return True
    data = _preset_file_data(planner)
    if data is not None:
        return isinstance(data, Mapping) and data.get("family") == "mppi"
    return isinstance(planner, Mapping) and planner.get("family") == "mppi"


#: A preset's Params keys that describe its robot: a robot profile replaces them.
ROBOT_KEYS = tuple(key for key in (*ROBOT_FIELDS, *OPTIONAL_FIELDS, "robot_radius")
                   if key != "dt")


def make_mppi_planner(planner: str | MPPIPreset | Mapping[str, Any] = "mppi", *,
                      robot: str | os.PathLike | RobotProfile | Mapping[str, Any] | None = None,
                      **overrides: Any) -> MPPIPlanner:
    """An :class:`MPPIPlanner` from an MPPI preset name, preset or mapping, with overrides
    (Params fields, MPPI settings, critic weights, ``<critic>.<option>``).

    ``robot`` (a profile name, file, :class:`RobotProfile` or mapping; None: the
    preset's ``robot``, if any) is the robot the planner runs on. A preset that names no
    robot (the shipped ``mppi``, ``mppi-table-i``, ``mcdwa import nav2``'s) carries its
    robot in ``params``: an explicit profile *replaces* those keys (:data:`ROBOT_KEYS`:
    limits, accelerations, radius, margin), so the layers are ``Params()``, the profile,
    the preset's other ``params``, ``overrides``. A preset that names a robot (what
    :meth:`MPPIPlanner.to_preset` writes for a planner built on one) holds deviations from
    it, layered as the DWA presets: the profile, all the preset's ``params``,
    ``overrides``. The control period stays the preset's (MPPI's period is model_dt,
    Nav2's ``setOffset``), not the profile's ``dt``. A polygon profile gives the planner its
    padded footprint, which the simulator and the Cost / Obstacles critics check (Nav2's
    ``consider_footprint: true``). Without a profile the robot is a disc of the preset's
    ``robot_radius``.
    """
    if isinstance(planner, MPPIPreset):
        preset = planner
    elif isinstance(planner, Mapping):
        preset = MPPIPreset.from_dict(planner, source="inline preset")
    elif isinstance(planner, str | os.PathLike) and str(planner) in MPPI_PRESETS:
        preset = MPPI_PRESETS[str(planner)]
    elif (data := _preset_file_data(planner)) is not None:
        preset = MPPIPreset.from_dict(data, source=str(planner))
    else:
        raise PresetError(f"unknown MPPI planner {planner!r}; known: {', '.join(MPPI_PRESETS)}")
    settings = MPPISettings().replace(**preset.mppi)
    if robot is None and preset.robot is None:
        profile, params = None, Params().replace(**preset.params)
    else:
        # a preset's relative robot file is read beside the preset (what write_import writes)
        folder = (Path(preset.source).parent if robot is None and preset.source
                  and Path(preset.source).is_file() else None)
        profile = load_robot(preset.robot if robot is None else robot, relative_to=folder)
        own = {k: v for k, v in preset.params.items()
               if preset.robot is not None or k not in ROBOT_KEYS}
        own.setdefault("dt", settings.model_dt)
        params = profile.base_params().replace(**own)
    built = MPPIPlanner(preset.name, params, preset.terms, settings, preset.description,
                        robot=profile)
    check_period(built)
    return built.with_params(**overrides) if overrides else built


def check_period(planner: MPPIPlanner) -> None:
    """Nav2's Optimizer::setOffset: the control period must equal model_dt."""
    if abs(planner.params.dt - planner.settings.model_dt) > 1e-9:
        raise ParameterError(f"dt = {planner.params.dt} s must equal model_dt = "
                             f"{planner.settings.model_dt} s for MPPI (Nav2 shifts the "
                             "sequence by one step per control period)")


# --------------------------------------------------------------------- the planner
@dataclass(frozen=True)
class MPPIPlanner:
    """An MPPI planner: robot parameters, optimizer settings and the critic list.

    Attributes
    ----------
    name : str
    params : Params
        Robot limits (v_min..v_max, ±yaw_rate, accel_max, yaw_accel_max), radius, dt (the
        control period = model_dt) and the global-path parameters.
    terms : tuple of TermUse, the critics with weights and options
    settings : MPPISettings
    description : str
    """

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    name: str
    params: Params
    terms: tuple[TermUse, ...]
    settings: MPPISettings = field(default_factory=MPPISettings)
    description: str = ""
    weight_rule: None = None
    family: str = "mppi"
    robot: RobotProfile | None = None  # the profile the limits came from (None: the preset's)

    @property
    def weights(self) -> dict[str, float]:
        return {use.term: use.weight for use in self.terms}

    @property
    def episode_step_scale(self) -> int:
        """Cycles of this planner per 0.1 s (Table I's period): the bench multiplies its step
        limits by it so that MPPI at 20 Hz gets the same simulated time."""
        return max(1, int(round(0.1 / self.params.dt)))

    def options(self, key: str) -> Mapping[str, Any]:
        for use in self.terms:
            if use.term == key:
                return use.options
        raise ParameterError(f"planner {self.name} does not use critic {key!r}")

    def with_params(self, **overrides: Any) -> MPPIPlanner:
        """A validated copy: a key is a Params field, an MPPI setting (``batch_size``,
        ``temperature``, ``vx_std``...), a critic key (its weight), ``<critic>.<option>``
        or ``weights`` (a mapping critic -> weight)."""
        fields, mppi, weights, options = {}, {}, {}, {}
        mppi_fields = MPPISettings.__dataclass_fields__
        for key, value in overrides.items():
            parts = split_option_key(key)
            if key == "weights":
                if not isinstance(value, Mapping):
                    raise ParameterError(f"weights must be a mapping of critic -> weight, "
                                         f"got {value!r}")
                for term, weight in value.items():
                    weights[get_term(term).key] = check_weight(term, weight)
            elif parts is not None:
                options.setdefault(get_term(parts[0]).key, {})[parts[1]] = value
            elif key in TERMS:
                weights[key] = check_weight(key, value)
            elif key in mppi_fields:
                mppi[key] = value
            elif key in Params.__dataclass_fields__:
                fields[key] = value
            else:
                raise ParameterError(
                    f"unknown parameter {key!r}; known: {', '.join(Params.__dataclass_fields__)}"
                    f", MPPI settings ({', '.join(mppi_fields)}), a critic weight or "
                    "<critic>.<option>")
        params = self.params.replace(**fields) if fields else self.params
        settings = self.settings.replace(**mppi) if mppi else self.settings
        if "model_dt" in mppi and "dt" not in fields:  # keep the period equal to model_dt
            params = params.replace(dt=settings.model_dt)
        uses = {use.term: use for use in self.terms}
        for key, weight in weights.items():
            previous = uses.get(key)
            uses[key] = TermUse(key, weight, previous.options if previous else MappingProxyType(
                get_term(key).default_options()))
        for key, changed in options.items():
            if key not in uses:
                uses[key] = TermUse(key, 0.0, MappingProxyType(get_term(key).default_options()))
            merged = get_term(key).check_options({**uses[key].options, **changed})
            uses[key] = TermUse(key, uses[key].weight, MappingProxyType(merged))
        for key in uses:
            if not isinstance(get_term(key).create(), _critics.MPPICritic):
                raise ParameterError(f"MPPI planner {self.name}: {key!r} is not an MPPI "
                                     "critic (the mppi_* terms)")
        built = MPPIPlanner(self.name, params, tuple(uses.values()), settings,
                            self.description, robot=self.robot)
        check_period(built)
        return built

    def value(self, name: str) -> Any:
        parts = split_option_key(name)
        if parts is not None:
            uses = {use.term: use for use in self.terms}
            if parts[0] in uses:
                return uses[parts[0]].options[get_term(parts[0]).option(parts[1]).name]
            return get_term(parts[0]).option(parts[1]).default
        if name in TERMS:
            return self.weights.get(name, 0.0)
        if name in MPPISettings.__dataclass_fields__:
            return getattr(self.settings, name)
        if name in Params.__dataclass_fields__:
            return getattr(self.params, name)
        raise ParameterError(f"unknown parameter {name!r}")

    def to_preset(self, *, name: str | None = None,
                  description: str | None = None) -> MPPIPreset:
        """This planner as a preset: on a registered (or file) robot profile it names the
        profile and keeps the parameters that differ from it; else every parameter that
        differs from Table I's (the robot in ``params``)."""
        defaults, mppi_defaults = Params(), MPPISettings()
        robot = None
        if self.robot is not None:
            registered = ROBOTS.get(self.robot.name) == self.robot
            robot = self.robot.name if registered else (self.robot.source or None)
            if robot is not None:
                defaults = self.robot.base_params()
        params = {k: v for k, v in self.params.to_dict().items() if v != getattr(defaults, k)}
        mppi = {k: v for k, v in self.settings.to_dict().items()
                if v != getattr(mppi_defaults, k)}
        return MPPIPreset(name or self.name,
                          self.description if description is None else description,
                          self.terms, MappingProxyType(params), MappingProxyType(mppi),
                          robot=robot)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "family": "mppi",
                "params": self.params.to_dict(), "mppi": self.settings.to_dict(),
                "terms": [{"term": u.term, "weight": u.weight, "options": dict(u.options)}
                          for u in self.terms],
                "weight_rule": None,
                "robot": None if self.robot is None else self.robot.name}

    @property
    def footprint(self) -> Footprint:
        """The robot's body: its profile's padded polygon, else the disc of
        ``params.robot_radius`` (as :attr:`mcdwa.dwa.planners.Planner.footprint`)."""
        padded = None if self.robot is None else self.robot.padded_footprint
        if padded is None:
            return Footprint.disc(self.params.robot_radius)
        return Footprint.polygon(padded)

    def path_clearance_radius(self) -> float:
        """The clearance A* keeps: radius + margin, m (a polygon: its inscribed radius +
        margin, as the DWA planners)."""
        footprint = self.footprint
        radius = self.params.robot_radius if footprint.is_disc else footprint.inscribed
        return radius + self.params.safety_margin

    def plan_path(self, grid: GridMap, start: Any, goal: Any) -> np.ndarray:
        """The global path: the same A* as the DWA planners (radius + margin inflation)."""
        return astar(grid, start, goal, clearance=self.path_clearance_radius(),
                     preferred_clearance=self.params.path_clearance)

    def controller(self) -> MPPIController:
        return MPPIController(self)

    def step(self, state: Any, grid: GridMap, path: Any, goal: Any, *, obstacles: Any = None,
             history: Any = None, warm_start: Any = None) -> MPPIDecision:
        """One cycle from a fresh controller (zero warm start unless ``warm_start`` is given,
        shape (time_steps, 2))."""
        return MPPIController(self).plan(state, grid, path, goal, obstacles=obstacles,
                                         history=history, warm_start=warm_start)


# --------------------------------------------------------------------- the controller
def critic_cost(weight: float, term: np.ndarray, power: int) -> np.ndarray:
    """A critic's cost (weight · term) ** cost_power, (K,) (CriticManager)."""
    return (weight * term) ** power


def score_critics(uses: tuple[TermUse, ...], instances: Mapping[str, Any], rollouts: np.ndarray,
                  cycle: Cycle, clock: Any = None
                  ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], bool]:
    """Every critic's term and cost (weight · term) ** cost_power (CriticManager), (K,)
    each, and whether a critic found every sample in collision (Nav2's fail_flag)."""
    raw, weighted, fail = {}, {}, False
    for use in uses:
        critic = instances[use.term]
        critic.prepare(cycle)
        term = get_term(use.term).checked(critic.term(rollouts, cycle), len(rollouts))
        raw[use.term] = term
        weighted[use.term] = critic_cost(use.weight, term, critic.power)
        fail = fail or critic.fail
        if clock is not None:
            clock.lap(use.term)
    return raw, weighted, fail


class _Stopwatch:
    """Accumulates perf_counter laps into a dict (does nothing without one)."""

    def __init__(self, timings: dict[str, float] | None) -> None:
        self.timings, self.last = timings, 0.0

    def start(self) -> None:
        if self.timings is not None:
            self.last = time.perf_counter()

    def lap(self, stage: str) -> None:
        if self.timings is not None:
            now = time.perf_counter()
            self.timings[stage] = self.timings.get(stage, 0.0) + now - self.last
            self.last = now


class MPPIController:
    """One robot's run of an MPPI planner (see the module docstring).

    Attributes
    ----------
    planner : MPPIPlanner
    terms : dict of critic key -> MPPICritic instance
    warm_start : ndarray of shape (T, 2), the sequence the next cycle starts from
    control_history : ndarray of shape (4, 2)
    cycle_index : int, executed cycles (the noise of a cycle is drawn from
        ``SeedSequence([seed, cycle_index])``, so a cycle is reproducible)
    """

    def __init__(self, planner: MPPIPlanner) -> None:
        self.planner = planner
        self.terms = {use.term: get_term(use.term).create(use.options) for use in planner.terms}
        self.cycle_index = 0
        self._path_key: tuple | None = None
        self._dense_path: np.ndarray | None = None
        self._scratch: np.ndarray | None = None  # the noise buffer, reused (not state)
        self.reset()

    def reset(self) -> None:
        """Optimizer::reset: a zero sequence and history (the noise count goes on)."""
        steps = self.planner.settings.time_steps
        self.warm_start = np.zeros((steps, 2))
        self.control_history = np.zeros((4, 2))
        for term in self.terms.values():
            term.reset()

    def with_planner(self, planner: Any) -> Any:
        """A controller of ``planner`` keeping the warm start (if time_steps is unchanged);
        a DWA planner gets a fresh controller of its own."""
        if not isinstance(planner, MPPIPlanner):
            return planner.controller()
        new = MPPIController(planner)
        new.cycle_index = self.cycle_index
        if planner.settings.time_steps == self.planner.settings.time_steps:
            new.warm_start = self.warm_start.copy()
            new.control_history = self.control_history.copy()
        return new

    def state(self) -> dict[str, Any]:
        """What this controller carries between cycles, JSON-able (a shared REST session
        store saves it): the warm start, the SG history, the cycle count (the noise seed)
        and the critics' memory; :meth:`restore` takes it back."""
        terms = {key: state for key, term in self.terms.items() if (state := term.state())}
        return {**terms, OPTIMIZER_STATE: {"warm_start": self.warm_start.tolist(),
                                           "control_history": self.control_history.tolist(),
                                           "cycle_index": int(self.cycle_index)}}

    def restore(self, states: Mapping[str, Any]) -> None:
        """Take back :meth:`state` (a warm start of another time_steps is ignored)."""
        for key, state in states.items():
            if key in self.terms:
                self.terms[key].restore(state)
        saved = states.get(OPTIMIZER_STATE)
        if saved:
            warm = np.asarray(saved["warm_start"], dtype=float)
            if warm.shape == self.warm_start.shape:
                self.warm_start = warm
                self.control_history = np.asarray(saved["control_history"],
                                                  dtype=float).reshape(4, 2)
            self.cycle_index = int(saved["cycle_index"])

    def debrief(self, decision: Decision) -> None:
        """The decision's command was executed: keep its shifted sequence and history."""
        if isinstance(decision, MPPIDecision) and decision.next_warm_start.shape == \
                self.warm_start.shape:
            self.warm_start = decision.next_warm_start.copy()
            self.control_history = decision.control_history.copy()
            self.cycle_index = decision.cycle_index + 1
        for term in self.terms.values():
            term.debrief(decision)

    def _plan_points(self, path: np.ndarray | None) -> np.ndarray | None:
        """The global path resampled at path_resolution (kept while the path is the same)."""
        if path is None:
            return None
        key = (path.shape, path.tobytes().__hash__(), self.planner.settings.path_resolution)
        if key != self._path_key:
            self._path_key = key
            self._dense_path = _critics.resample_path(path, self.planner.settings.path_resolution)
        return self._dense_path

    def plan(self, state: Any, grid: GridMap, path: Any, goal: Any, *, obstacles: Any = None,
             history: Any = None, warm_start: Any = None,
             timings: dict[str, float] | None = None) -> MPPIDecision:
        """One MPPI cycle (Optimizer::evalControl); changes no state of the controller.

        ``warm_start`` (shape (time_steps, 2)) replaces the controller's own; ``timings``,
        if given, accumulates the seconds spent per stage (sampling, integration, each
        critic, control_cost, softmax, smoothing) for the speed benchmark.
        """
        clock = _Stopwatch(timings)
        planner, params, settings = self.planner, self.planner.params, self.planner.settings
        state = as_state(state)
        goal = as_point(goal, "goal")
        path = as_path(path)
        obstacles = as_obstacle_array(obstacles)
        history = np.zeros((0, 2)) if history is None else np.asarray(history, float).reshape(-1, 2)
        steps = settings.time_steps
        sequence = (self.warm_start.copy() if warm_start is None
                    else as_sequence(warm_start, steps).copy())
        control_history = self.control_history.copy()
        dense = self._plan_points(path)
        plan = _critics.local_plan(dense, state, prune_distance=settings.prune_distance)
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            [settings.seed, self.cycle_index])))
        dt = settings.model_dt
        limits = (params.v_min, params.v_max, params.yaw_rate_min, params.yaw_rate_max)
        accel = (-params.accel_max, params.accel_max, -params.yaw_accel_max,
                 params.yaw_accel_max)
        low, high = np.array(limits[0::2]), np.array(limits[1::2])
        footprint = planner.footprint
        start = sequence.copy()
        status, attempts = "ok", 0
        while True:
            for _ in range(settings.iteration_count):
                clock.start()
                base = sequence.copy()
                self._scratch = candidates = noise(rng, settings, out=self._scratch)
                candidates += base[None]
                if settings.clamp_raw_controls:
                    np.clip(candidates, low, high, out=candidates)
                clock.lap("sampling")
                rollouts = UNICYCLE.propagate(state, candidates, dt, steps,
                                              accel_limits=accel)
                clamped = rollouts[:, 1:, 3:5]  # the clamped cv, as driven (a view)
                clock.lap("integration")
                cycle = Cycle(state=state, goal=goal, params=params, rollouts=rollouts,
                              controls=clamped[:, 0], grid=grid, path=path,
                              obstacles=obstacles, velocity_history=history,
                              footprint=footprint)
                cycle.shared("mppi_plan", lambda: plan)
                raw, weighted, fail = score_critics(planner.terms, self.terms, rollouts, cycle,
                                                    clock)
                controls_cost = control_cost(clamped, base, settings)
                total = np.sum(list(weighted.values()), axis=0) + controls_cost
                clock.lap("control_cost")
                base_history = control_history
                weights, sequence, control_history = update_sequence(
                    total, clamped, control_history, state[3:5], limits, dt, accel,
                    settings.temperature, lap=clock.lap)
            if not fail:
                break
            attempts += 1  # Optimizer::fallback: a soft reset, then retry
            sequence, control_history = np.zeros((steps, 2)), np.zeros((4, 2))
            if attempts > settings.retry_attempt_limit:
                status = "no_valid_control"
                break
        collided = np.zeros(len(rollouts), bool)
        for term in self.terms.values():
            if getattr(term, "collides", None) is not None and len(term.collides) == len(
                    collided):
                collided |= term.collides
        command = sequence[0].copy()
        if status != "ok":  # Nav2 throws NoValidControl; the simulator gets a braking command
            command = np.array([
                np.clip(0.0, state[3] - params.accel_max * dt, state[3] + params.accel_max * dt),
                np.clip(0.0, state[4] - params.yaw_accel_max * dt,
                        state[4] + params.yaw_accel_max * dt)])
        optimal = np.ascontiguousarray(UNICYCLE.propagate(state, sequence[None], dt, steps)[0])
        order = np.argsort(-weights, kind="stable")
        count = len(rollouts)
        window = Window(max(params.v_min, state[3] - params.accel_max * dt),
                        min(params.v_max, state[3] + params.accel_max * dt),
                        max(params.yaw_rate_min, state[4] - params.yaw_accel_max * dt),
                        min(params.yaw_rate_max, state[4] + params.yaw_accel_max * dt), True)
        return MPPIDecision(
            planner=planner.name, controls=clamped[:, 0].copy(), rollouts=rollouts, raw=raw,
            normalised={k: v.copy() for k, v in raw.items()}, weighted=weighted,
            weights=planner.weights, total=total, constraints={},
            admissible=np.ones(count, bool), rejected_by=np.full(count, "", dtype="<U1"),
            best=int(order[0]), runner_up=int(order[1]) if count > 1 else -1,
            command=command, status=status, window=window,
            local_path=plan.points if plan is not None else np.zeros((0, 2)),
            path_heading=float(plan.yaws[0]) if plan is not None and len(plan.points) > 1
            else None, margins={}, state=state,
            sequences=clamped, softmax=weights, control_costs=controls_cost, sequence=sequence,
            optimal_trajectory=optimal, warm_start=start, next_warm_start=shift(sequence),
            control_history=control_history, cycle_index=self.cycle_index,
            noise_std=np.array([settings.vx_std, settings.wz_std]),
            temperature=settings.temperature, collided=collided,
            powers={use.term: int(self.terms[use.term].power) for use in planner.terms},
            base_sequence=base, base_history=base_history, limits=limits,
            accel_limits=accel, model_dt=dt)
