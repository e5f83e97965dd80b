"""One MPPI cycle as Nav2's ``Optimizer`` runs it (nav2_mppi_controller ``src/optimizer.cpp``,
``src/noise_generator.cpp``, ``include/nav2_mppi_controller/tools/utils.hpp``).

Per iteration (``iteration_count`` per cycle):

1. noise ε ~ N(0, σ) of shape (batch, time_steps) per axis (``NoiseGenerator``);
2. candidates cv = u + ε, u the (shifted) previous optimal sequence; clipped to the
   velocity limits (``clamp_raw_controls``) and, step by step, to the acceleration limits
   (``MotionModel::predict``; the clamped cv is what the costs and the mean see);
3. rollouts at model_dt (the one motion model, :meth:`mcdwa.motion.Unicycle.propagate`
   with the acceleration limits);
4. cost = Σ_critics (w · term)^p + γ/σ_v² Σ_t (cv_v − u_v)·u_v + γ/σ_ω² Σ_t (cv_ω − u_ω)·u_ω
   (``updateControlSequence``);
5. weights = softmax(−(c − min c) / temperature); u ← Σ_k weights_k · cv_k;
6. Savitzky–Golay smoothing with the 4-control history (``utils::savitskyGolayFilter``),
   then the velocity and acceleration limits from the current speed
   (``applyControlSequenceConstraints``).

The command is the first control of the new sequence; the controller shifts it by one
step for the next cycle (``shiftControlSequence``) once the command was executed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa import backend
from mcdwa.dwa.params import ParameterError, coerce

MAX_BATCH = 100_000
MAX_TIME_STEPS = 2_000

#: Savitzky–Golay quadratic, 9 points (utils.hpp)
SG_COEFFICIENTS = np.array([-21.0, 14.0, 39.0, 54.0, 59.0, 54.0, 39.0, 14.0, -21.0]) / 231.0


def _num(default, lo, hi, unit, help_text, *, integer=False, open_low=False):
    return field(default=default, metadata=MappingProxyType(dict(
        kind="int" if integer else "float", min=lo, max=hi, unit=unit, group="mppi",
        help=help_text, open_low=open_low)))


@dataclass(frozen=True)
class MPPISettings:
    """The optimizer's own parameters (Nav2's names); robot limits live in ``Params``.

    Build with :meth:`replace` to validate.
    """

    batch_size: int = _num(1000, 1, MAX_BATCH, "", "sampled control sequences per iteration",
                           integer=True)
    time_steps: int = _num(56, 2, MAX_TIME_STEPS, "", "steps of each sequence", integer=True)
    model_dt: float = _num(0.05, 0.0, 1.0, "s", "time step of the sequences; the control "
                           "period must equal it", open_low=True)
    iteration_count: int = _num(1, 1, 100, "", "optimisation iterations per cycle",
                                integer=True)
    temperature: float = _num(0.3, 0.0, 1e6, "", "softmax temperature", open_low=True)
    gamma: float = _num(0.015, 0.0, 1e6, "", "control cost weight γ")
    vx_std: float = _num(0.2, 0.0, 10.0, "m/s", "σ of the linear velocity noise",
                         open_low=True)
    wz_std: float = _num(0.4, 0.0, 20.0, "rad/s", "σ of the angular velocity noise",
                         open_low=True)
    retry_attempt_limit: int = _num(1, 0, 10, "", "soft resets after every sample collides",
                                    integer=True)
    prune_distance: float = _num(2.0, 0.0, 100.0, "m", "local plan length ahead of the robot",
                                 open_low=True)
    path_resolution: float = _num(0.05, 0.0, 1.0, "m", "spacing of the local plan points",
                                  open_low=True)
    seed: int = _num(0, 0, 2**63 - 1, "", "seed of the noise generator", integer=True)
    clamp_raw_controls: bool = field(default=True, metadata=MappingProxyType(dict(
        kind="bool", unit="", group="mppi",
        help="clip the sampled controls to the velocity limits")))

    def replace(self, **overrides: Any) -> MPPISettings:
        """A validated copy; ParameterError names the field and its range."""
        specs = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for key, value in overrides.items():
            if key not in specs:
                raise ParameterError(f"unknown MPPI parameter {key!r}; known: "
                                     f"{', '.join(specs)}")
            changes[key] = check_field(key, value, specs[key].metadata)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check_field(name: str, value: Any, meta) -> Any:
    """``coerce`` plus an open lower bound: ParameterError naming the field and range."""
    try:
        checked = coerce(name, value, meta)
    except ParameterError as exc:  # the open bound as "(min, max]"
        if not meta.get("open_low"):
            raise
        raise ParameterError(str(exc).replace(f"[{meta['min']},", f"({meta['min']},")) from None
    if meta.get("open_low") and not checked > meta["min"]:
        raise ParameterError(f"{name} = {value!r} {meta['unit']} is outside "
                             f"({meta['min']}, {meta['max']}]".replace("  ", " "))
    return checked


def settings_specs() -> dict[str, dict[str, Any]]:
    defaults = MPPISettings()
    return {f.name: {"default": getattr(defaults, f.name), **f.metadata}
            for f in dataclasses.fields(MPPISettings)}


# --------------------------------------------------------------------- the update pieces
def savitzky_golay(sequence: np.ndarray, history: np.ndarray) -> np.ndarray:
    """utils::savitskyGolayFilter over one axis, in place and in order as Nav2 does.

    Parameters
    ----------
    sequence : ndarray of shape (T,)
        Filtered in place for indices 0..T-2 (each filtered value feeds the next window;
        the last control is left as it is); sequences with T - 1 < 20 are left alone.
    history : ndarray of shape (4,)
        The previous commands, oldest first (pad the window's left end).
    """
    backend.get().savitzky_golay(sequence, np.ascontiguousarray(history, dtype=float),
                                 SG_COEFFICIENTS)
    return sequence


def apply_constraints(sequence: np.ndarray, speed: np.ndarray, limits: tuple, dt: float,
                      accel: tuple) -> np.ndarray:
    """applyControlSequenceConstraints: each control clipped to the velocity limits, then to
    one step of acceleration from the previous (the current speed for the first).

    Parameters
    ----------
    sequence : ndarray of shape (T, 2), changed in place
    speed : ndarray of shape (2,), the current [v, yaw_rate]
    limits : (v_min, v_max, w_min, w_max)
    accel : (a_min, a_max, α_min, α_max), a_min, α_min <= 0
    """
    v_min, v_max, w_min, w_max = limits
    v_last, w_last = float(speed[0]), float(speed[1])
    for t in range(len(sequence)):
        v = min(max(sequence[t, 0], v_min), v_max)
        w = min(max(sequence[t, 1], w_min), w_max)
        v = min(max(v, v_last + accel[0] * dt), v_last + accel[1] * dt)
        w = min(max(w, w_last + accel[2] * dt), w_last + accel[3] * dt)
        sequence[t] = v, w
        v_last, w_last = v, w
    return sequence


def shift(sequence: np.ndarray) -> np.ndarray:
    """shiftControlSequence: one step earlier, the last control repeated, (T, 2)."""
    out = np.empty_like(sequence)
    out[:-1] = sequence[1:]
    out[-1] = sequence[-1]  # Nav2: vx(size - 1) = vx(size - 2) after the shift
    return out


def control_cost(candidates: np.ndarray, sequence: np.ndarray, settings: MPPISettings
                 ) -> np.ndarray:
    """γ/σ_v² Σ_t (cv_v − u_v)·u_v + γ/σ_ω² Σ_t (cv_ω − u_ω)·u_ω, (K,).

    candidates : (K, T, 2) the (clamped) sampled controls, any layout (the rollouts'
    time-major velocity columns); sequence : (T, 2) the mean u. Computed as
    Σ_axis (c u)·cv − Σ c u² with c = γ/σ² per axis (a matrix-vector product per axis,
    over the (T, K) transpose, contiguous for time-major candidates).
    """
    scale = settings.gamma / np.array([settings.vx_std, settings.wz_std]) ** 2
    weighted = sequence * scale  # (T, 2)
    total = weighted[:, 0] @ candidates[:, :, 0].T
    total += weighted[:, 1] @ candidates[:, :, 1].T
    total -= float((weighted * sequence).sum())
    return total


def weighted_mean(weights: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Σ_k weights_k · cv_k, (T, 2): the new sequence (candidates (K, T, 2), any layout)."""
    out = np.empty(candidates.shape[1:])
    for axis in range(2):
        out[:, axis] = candidates[:, :, axis].T @ weights
    return out


def softmax_weights(costs: np.ndarray, temperature: float) -> np.ndarray:
    """softmax(−(c − min c)/temperature), (K,), summing to 1."""
    exponent = np.exp(-(costs - costs.min()) / temperature)
    return exponent / exponent.sum()


def update_sequence(costs: np.ndarray, candidates: np.ndarray, history: np.ndarray,
                    speed: np.ndarray, limits: tuple, dt: float, accel: tuple,
                    temperature: float, *, lap: Any = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 5 and 6 of an iteration: the samples' softmax weights, their weighted mean,
    smoothed with the control history and limited from the current speed.

    Parameters
    ----------
    costs : ndarray of shape (K,), every sample's whole cost
    candidates : ndarray of shape (K, T, 2), the (clamped) sampled controls, any layout
    history : ndarray of shape (4, 2), the SG history before this iteration (not changed)
    speed : ndarray of shape (2,), the current [v, yaw_rate]
    limits, accel : see :func:`apply_constraints`
    temperature : float, the softmax temperature
    lap : callable(str) or None, called after the softmax and after the smoothing (timings)

    Returns
    -------
    weights : ndarray of shape (K,)
    sequence : ndarray of shape (T, 2), the new optimal sequence
    history : ndarray of shape (4, 2), the SG history after this iteration
    """
    weights = softmax_weights(costs, temperature)
    sequence = weighted_mean(weights, candidates)
    if lap is not None:
        lap("softmax")
    for axis in range(2):
        savitzky_golay(sequence[:, axis], history[:, axis])
    history = np.vstack([history[1:], sequence[0]])
    apply_constraints(sequence, speed, limits, dt, accel)
    if lap is not None:
        lap("smoothing")
    return weights, sequence, history


def noise(rng: np.random.Generator, settings: MPPISettings, *,
          out: np.ndarray | None = None) -> np.ndarray:
    """ε of shape (batch, time_steps, 2): N(0, vx_std) and N(0, wz_std) (into ``out``)."""
    shape = (settings.batch_size, settings.time_steps, 2)
    if out is None or out.shape != shape:
        out = np.empty(shape)
    rng.standard_normal(out=out)
    out *= np.array([settings.vx_std, settings.wz_std])
    return out


def is_finite_number(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False
