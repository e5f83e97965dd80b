"""What one redraw shows, computed without viser: the snapshot, the explain stages, status.

A :class:`Frame` is taken under the playground's lock: the live cycle, or a past
cycle from the history (frozen) re-scored with the planner's current weights by
:func:`mcdwa.dwa.rescore.rescore`, so moving a weight slider on a frozen cycle
changes its choice and colours but never the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mcdwa import Decision, GridMap, Params, Planner
from mcdwa.dwa.rescore import rescore

from .colours import _number, quantities
from .figures import FigureAxes
from .settings import ViewSettings
from .state import RUNNING, Playground, outcome_of

#: (title, what the stage shows): the explain-this-cycle step-through, stages 1..9
EXPLAIN_STAGES = (
    ("velocity space", "V_s: every (v, ω) the robot may command, v in [{v_min:g}, {v_max:g}] "
     "m/s and ω in [{w_min:g}, {w_max:g}] rad/s (the grey box of the figure below)."),
    ("dynamic window", "V_d: what is reachable from the current (v, ω) = ({v0:.2f}, {w0:+.2f}) "
     "(red cross): dashed, within one period Δt = {dt:g} s{ramp}."),
    ("samples", "The window is sampled on a {n_v} × {n_w} grid: K = {k} candidates (dots in "
     "the figure; in the scene, where each is after one period)."),
    ("rollouts", "Each candidate is rolled out for the horizon T = {horizon:g} s "
     "({steps} steps): the fan of {k} trajectories."),
    ("constraints", "Hard constraints remove candidates, coloured by the first that "
     "rejects them: {rejections}. {admissible} remain admissible."),
    ("raw values", "Each term scores every candidate; here `{term}` raw ({unit}), over the "
     "admissible ones from {low} to {high}."),
    ("normalisation", "`{term}` normalised ({method}) over the admissible candidates, so "
     "terms of different units can be added: best 1, worst 0."),
    ("weighted sum", "total = Σ weight × normalised over {terms} terms; the colours now "
     "show the total, from {low} to {high}."),
    ("choice", "The highest total wins: #{best} (white) with {best_total}, ahead of the "
     "runner-up #{runner_up} (cyan) by {margin}. The robot executes v = {v:.3f} m/s, "
     "ω = {w:+.3f} rad/s for one period."),
)


@dataclass
class Frame:
    """One redraw's data (see :meth:`app.viewer.viewer.Viewer.frame`)."""

    decision: Decision | None
    state: np.ndarray
    params: Params
    robots: dict[str, tuple]
    obstacles: np.ndarray
    grid: GridMap
    goal: np.ndarray
    start: np.ndarray
    metrics: dict[str, dict]
    status: str
    series: dict[str, list[dict[str, float]]]
    frozen_step: int | None
    steps: int
    first_kept: int
    rescore_note: str
    version: int
    stage: int = 0
    coloring: Any = None
    pinned: int | None = None
    margins: dict[str, dict] | None = None
    sensitivity: dict[str, Any] | None = None
    figure: np.ndarray | None = None  # the (v, ω) figure, (H, W, 3) uint8
    pin_note: str = ""  # why a pin moved to another index, or was dropped
    figure_axes: FigureAxes | None = None
    sensed: GridMap | None = None  # the main robot's sensed costmap (sensing on)
    scan: tuple | None = None  # its last scan: (x, y, angles (B,), ranges (B,))


def rescored(decision: Decision, planner: Planner) -> tuple[Decision, str]:
    """A frozen cycle under the planner's current weights (its own terms only), and a note."""
    if planner.weight_rule is not None:
        return decision, (f"{planner.name} sets its weights per cycle ({planner.weight_rule} "
                          "rule): the frozen cycle is shown as it was, not re-scored.")
    weights = {key: planner.weights.get(key, 0.0) for key in decision.term_keys}
    if all(weights[key] == decision.weights[key] for key in weights):
        return decision, ""
    again = rescore(decision, weights)
    moved = ("the choice moves from "
             f"#{decision.best} to #{again.best}" if again.best != decision.best
             else f"the choice stays #{again.best}")
    if getattr(decision, "objective", "") == "cost":  # MPPI: the same samples re-weighted
        moved = (moved.replace("the choice", "the cheapest sample") +
                 "; the softmax-weighted mean of the same samples gives the command "
                 f"(v, ω) = ({again.command[0]:.3f}, {again.command[1]:+.3f}) (was "
                 f"({decision.command[0]:.3f}, {decision.command[1]:+.3f}))")
    return again, f"Re-scored with the current weights: {moved}."


def explain_colouring(stage: int, decision: Decision, settings: ViewSettings) -> tuple[str, str]:
    """(quantity, value kind) the candidates are coloured by at an explain stage (0 = off)."""
    if stage and getattr(decision, "objective", "") == "cost":
        return mppi_explain_colouring(stage, decision, settings)
    options = quantities(decision)
    if stage == 0:
        quantity = settings.color_by if settings.color_by in options else "total"
        return quantity, settings.value_kind
    if stage == 5:
        return "rejected_by", "weighted"
    if stage in (6, 7):
        return explain_term(decision, settings), "raw" if stage == 6 else "normalised"
    return "total", "weighted"


def explain_term(decision: Decision, settings: ViewSettings) -> str:
    """The term the raw / normalised stages show: the coloured one, else the first."""
    return settings.color_by if settings.color_by in decision.raw else decision.term_keys[0]


def explain_text(stage: int, decision: Decision, params: Params, state: np.ndarray,
                 settings: ViewSettings, coloring: Any) -> str:
    """Markdown: "stage i/9 — title" and the sentence for this cycle's numbers."""
    if getattr(decision, "objective", "") == "cost":
        return mppi_explain_text(stage, decision, params, state, settings, coloring)
    title, template = EXPLAIN_STAGES[stage - 1]
    counts = {name: int((decision.rejected_by == name).sum()) for name in decision.constraints}
    term = explain_term(decision, settings)
    from mcdwa import TERMS

    best, second = decision.best, decision.runner_up
    values = dict(
        v_min=params.v_min, v_max=params.v_max, w_min=params.yaw_rate_min,
        w_max=params.yaw_rate_max, v0=float(state[3]), w0=float(state[4]), dt=params.dt,
        ramp=("; solid: reachable over the horizon T, the box the ramped rollouts sample"
              if params.rollout_model == "ramp" else ""),
        n_v=params.v_samples, n_w=params.yaw_rate_samples, k=len(decision.controls),
        horizon=params.horizon, steps=decision.rollouts.shape[1] - 1,
        rejections=", ".join(f"{name} {n}" for name, n in counts.items() if n) or "none",
        admissible=int(decision.admissible.sum()), term=term,
        unit=TERMS[term].unit or "no unit" if term in TERMS else "", method=params.normalization,
        low=_number(coloring.low) if coloring else "", high=_number(coloring.high)
        if coloring else "", terms=len(decision.term_keys), best=best,
        best_total=_number(decision.total[best]) if best >= 0 else "—", runner_up=second,
        margin=_number(decision.total[best] - decision.total[second])
        if best >= 0 and second >= 0 else "—",
        v=float(decision.command[0]), w=float(decision.command[1]))
    if stage == 9 and decision.status == "recovery":
        return (f"**{stage}/9 — {title}.** A recovery behaviour of the navigator drives the "
                f"robot this cycle, not the planner's best candidate: v = {values['v']:.3f} "
                f"m/s, ω = {values['w']:+.3f} rad/s (the status line says which one and why).")
    if stage == 9 and best < 0:
        return (f"**{stage}/9 — {title}.** No candidate is admissible: the robot brakes "
                f"with the fallback v = {values['v']:.3f} m/s, ω = {values['w']:+.3f} rad/s.")
    return f"**{stage}/9 — {title}.** " + template.format(**values)


def status_text(pg: Playground, frozen: int | None, playing: bool = True) -> str:
    """Markdown status line: time, step, each robot's outcome (ghosts still running say so);
    an episode not over is **playing** or **paused** (``playing``)."""
    head = (f"cycle **{frozen}** of {pg.steps} (frozen; weights re-score it)"
            if frozen is not None else f"t = {pg.sim_time:.1f} s, step {pg.steps}")
    main = outcome_of(pg.main)
    running_ghosts = [name for name, ghost in pg.ghosts.items() if not ghost.done]
    navigator = getattr(pg.main, "navigator", None)
    if navigator is not None and (navigator.active is not None or navigator.failed):
        head += f" — {navigator.status()}"  # which recovery runs, and why
    if main == RUNNING:
        return f"{head}, **{'playing' if playing else 'paused'}**"
    if running_ghosts:
        return (f"{head}, main robot: **{main}**; ghosts still running: "
                f"{', '.join(running_ghosts)}")
    return f"{head}, **{main}** — episode over"


# ------------------------------------------------------------------ MPPI (issue 20)
#: MPPI's stages of "explain this cycle", as many as DWA's (the same buttons): sample,
#: integrate, score, softmax, average + smooth + shift.
MPPI_EXPLAIN_STAGES = ("control space", "sampling distribution", "samples", "integrate",
                       "constraints are costs", "critic costs", "total cost", "softmax",
                       "average, smooth, shift")


def mppi_explain_colouring(stage: int, decision: Decision,
                           settings: ViewSettings) -> tuple[str, str]:
    """(quantity, value kind) an MPPI cycle's samples are coloured by at an explain stage:
    5 the collision critic's cost, 6 the explained critic's cost, 7 the total, 8-9 the
    softmax weight (1-4: the total; stages 1-3 draw no rollouts)."""
    if stage == 5:
        for key in ("mppi_cost", "mppi_obstacles", "mppi_constraint"):
            if key in decision.weighted:
                return key, "weighted"
    if stage == 6:
        return mppi_explain_term(decision, settings), "weighted"
    if stage >= 8:
        return "softmax", "weighted"
    return "total", "weighted"


def mppi_explain_term(decision: Decision, settings: ViewSettings) -> str:
    """The critic the critic-costs stage shows: the coloured one, else the one of largest
    spread between samples (:func:`critic_dominance`)."""
    if settings.color_by in decision.weighted:
        return settings.color_by
    return critic_dominance(decision)["widest"] or decision.term_keys[0]


def critic_dominance(decision: Decision) -> dict[str, Any]:
    """Which critic dominated an MPPI cycle, two ways over the K samples: the largest mean
    cost (its share of the mean total) and the largest spread (standard deviation: the
    differences between samples are what the softmax weighs)."""
    costs = {key: np.asarray(value, float) for key, value in decision.weighted.items()}
    means = {key: float(value.mean()) for key, value in costs.items()}
    spreads = {key: float(value.std()) for key, value in costs.items()}
    total = float(np.mean(decision.total)) if len(decision.total) else 0.0
    largest = max(means, key=means.get) if means else ""
    widest = max(spreads, key=spreads.get) if spreads else ""
    return {"largest": largest, "mean": means.get(largest, 0.0), "total": total,
            "widest": widest, "spread": spreads.get(widest, 0.0)}


def effective_sample_size(weights: np.ndarray) -> float:
    """1 / Σ w² of softmax weights (sum 1): K for equal weights, 1 when one sample has all."""
    weights = np.asarray(weights, float)
    return float(1.0 / np.sum(weights * weights)) if len(weights) else 0.0


def mppi_explain_text(stage: int, decision: Decision, params: Params, state: np.ndarray,
                      settings: ViewSettings, coloring: Any) -> str:
    """Markdown: "stage i/9 — title" and what this MPPI cycle did, in its own numbers."""
    title = MPPI_EXPLAIN_STAGES[stage - 1]
    count = len(decision.controls)
    steps = decision.sequences.shape[1] if decision.sequences.ndim == 3 else 0
    window = decision.window
    warm = np.asarray(decision.warm_start, float)
    v_c, w_c = (float(warm[0, 0]), float(warm[0, 1])) if len(warm) else (0.0, 0.0)
    sigma_v, sigma_w = (float(x) for x in decision.noise_std)
    total = np.asarray(decision.total, float)
    cheapest = int(np.argmin(total)) if count else -1
    weights = np.asarray(decision.softmax, float)
    low = _number(coloring.low) if coloring else ""
    high = _number(coloring.high) if coloring else ""
    head = f"**{stage}/9 — {title}.** "
    if stage == 1:
        return head + (f"MPPI commands (v, ω) within the limits: v in [{params.v_min:g}, "
                       f"{params.v_max:g}] m/s, ω in [{params.yaw_rate_min:g}, "
                       f"{params.yaw_rate_max:g}] rad/s (the grey box). It has no grid of "
                       "candidates: it perturbs a whole control sequence.")
    if stage == 2:
        return head + (f"The cycle starts from the warm start: last cycle's optimal sequence "
                       f"shifted by one step, {steps} controls of model_dt = {params.dt:g} s; "
                       f"its first control is v = {v_c:.2f} m/s, ω = {w_c:+.2f} rad/s (◇). "
                       f"Every control of every sample gets noise N(0, σ), σ_v = {sigma_v:.3g} "
                       f"m/s, σ_ω = {sigma_w:.3g} rad/s (ellipses: 1σ, 2σ), is clipped to the "
                       "limits, and each step is clamped to one model_dt of acceleration: "
                       f"from the current ({float(state[3]):.2f}, {float(state[4]):+.2f}) "
                       f"(red cross) the first control can reach v {window.v_lo:.2f} → "
                       f"{window.v_hi:.2f} m/s, ω {window.yaw_rate_lo:.2f} → "
                       f"{window.yaw_rate_hi:.2f} rad/s (dashed box).")
    if stage == 3:
        controls = np.asarray(decision.controls, float)
        edge = int((np.isclose(controls[:, 0], window.v_lo)
                    | np.isclose(controls[:, 0], window.v_hi)
                    | np.isclose(controls[:, 1], window.yaw_rate_lo)
                    | np.isclose(controls[:, 1], window.yaw_rate_hi)).sum())
        return head + (f"K = {count} samples of {steps} controls each ({count * steps} noise "
                       f"draws per axis). The dots are their first controls: {edge} of "
                       f"{count} lie on the box's edge (clamped by the limits or the "
                       "acceleration).")
    if stage == 4:
        return head + (f"Each sample's controls are integrated with the unicycle model for "
                       f"{steps} × {params.dt:g} s = {steps * params.dt:g} s: the fan of "
                       f"{count} trajectories.")
    if stage == 5:
        collided = int(np.asarray(decision.collided, bool).sum())
        over = (int((np.asarray(decision.raw["mppi_constraint"]) > 0).sum())
                if "mppi_constraint" in decision.raw else None)
        limits = (f"the Constraint critic charges {over} of them for leaving the velocity "
                  "limits; " if over is not None else "")
        return head + (f"MPPI removes no sample: limits and obstacles are costs. Here "
                       f"{limits}the collision critic finds {collided} of {count} in "
                       "collision and charges each its collision_cost (colours: its cost"
                       f", {low} to {high}).")
    if stage == 6:
        term = mppi_explain_term(decision, settings)
        dominant = critic_dominance(decision)
        return head + (f"Each critic gives every sample a cost (weight · term)^power; here "
                       f"`{term}` from {low} to {high}. Largest mean cost: "
                       f"`{dominant['largest']}` ({_number(dominant['mean'])}; the mean "
                       f"total is {_number(dominant['total'])}); largest spread between "
                       f"samples, which is what moves the weights: `{dominant['widest']}` "
                       f"(standard deviation {_number(dominant['spread'])}).")
    if stage == 7:
        control = np.asarray(decision.control_costs, float)
        return head + (f"total = Σ critic costs + the control cost γ/σ² Σ u·(cv − u) "
                       f"({_number(control.min())} to {_number(control.max())}). The "
                       f"cheapest sample is #{cheapest} with {_number(total[cheapest])}; "
                       f"median {_number(np.median(total))}, dearest "
                       f"{_number(total.max())}.")
    if stage == 8:
        ess = effective_sample_size(weights)
        order = np.sort(weights)[::-1]
        carry = int(np.searchsorted(np.cumsum(order), 0.9) + 1) if count else 0
        return head + (f"weights = softmax(−(c − min c) / λ), λ = {decision.temperature:.3g}: "
                       f"the cheapest sample #{decision.best} gets {_number(weights.max())}; "
                       f"the effective sample size 1/Σw² is {ess:.1f} of {count}, and "
                       f"{min(carry, count)} samples carry 90 % of the weight (colours: the "
                       "weight, log scale).")
    v, w = float(decision.command[0]), float(decision.command[1])
    if decision.status == "recovery":
        return head + (f"A recovery behaviour of the navigator drives the robot this cycle, "
                       f"not MPPI's sequence: v = {v:.3f} m/s, ω = {w:+.3f} rad/s.")
    if decision.status != "ok":
        return head + (f"Every sample collided, also after the soft resets: no valid control "
                       f"({decision.status}); the robot brakes with v = {v:.3f} m/s, "
                       f"ω = {w:+.3f} rad/s.")
    best = decision.controls[decision.best]
    return head + (f"The new sequence is the weighted mean of the samples' controls, "
                   "Savitzky–Golay smoothed and clamped to the limits. The robot executes "
                   f"its first control, v = {v:.3f} m/s, ω = {w:+.3f} rad/s (black ring), "
                   f"for {params.dt:g} s; the heaviest sample's own first control was "
                   f"({float(best[0]):.3f}, {float(best[1]):+.3f}) (white). The sequence "
                   "shifted by one step is the next cycle's warm start.")
