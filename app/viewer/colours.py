"""Colours and HTML of one planning cycle: what the scene and the panels show of a Decision.

No viser import. :func:`candidate_colors` gives one RGB colour per candidate
(by total, by the constraint that rejected it, or by one term);
:func:`segments` / :func:`segment_colors` turn rollouts into the line
segments of one ``add_line_segments`` call; :func:`breakdown_table`,
:func:`vspace_caption`, :func:`sensitivity_table` and :func:`metrics_table` are the
panels' HTML (the velocity-space figure is :mod:`app.viewer.figures`).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mcdwa import CONSTRAINTS, TERMS, Decision

# Colour maps: piecewise-linear through a few control points (sRGB, 0..255).
VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98],
                    [253, 231, 37]], dtype=float)
INADMISSIBLE_GREY = np.array([90, 90, 96], dtype=np.uint8)
ADMISSIBLE_COLOR = (46, 204, 113)
#: Colours for constraints that name none (a registered one, or a term's own such as
#: Oscillation), picked by the key; hues kept away from the viridis scale
#: (purple-blue-green-yellow) so a rejected cell never reads as a score.
EXTRA_CONSTRAINT_PALETTE = ((188, 143, 143), (128, 128, 0), (255, 187, 120), (127, 127, 127),
                            (196, 156, 148), (140, 20, 60))


class _ConstraintColors(Mapping):
    """Constraint key -> RGB: the constraint's own colour (:class:`mcdwa.Constraint`), else a
    palette colour fixed by the key; plus "admissible". Iterates over the registered ones."""

    def __getitem__(self, name: str) -> tuple[int, int, int]:
        if name == "admissible":
            return ADMISSIBLE_COLOR
        constraint = CONSTRAINTS.get(name)
        if constraint is not None and constraint.color is not None:
            return constraint.color
        palette = EXTRA_CONSTRAINT_PALETTE
        return palette[zlib.crc32(name.encode()) % len(palette)]

    def __iter__(self) -> Iterator[str]:
        return iter(("admissible", *CONSTRAINTS))

    def __len__(self) -> int:
        return 1 + len(CONSTRAINTS)


#: One colour per constraint, plus "admissible" (a live view of the registry).
CONSTRAINT_COLORS: Mapping[str, tuple[int, int, int]] = _ConstraintColors()
VALUE_KINDS = ("weighted", "normalised", "raw")
CHOSEN_COLOR = (255, 255, 255)  # drawn over a black outline, so it shows on any ground
RUNNER_UP_COLOR = (0, 229, 255)
PINNED_COLOR = (230, 0, 200)
OUTLINE_COLOR = (0, 0, 0)


def colormap(fraction: np.ndarray) -> np.ndarray:
    """Viridis-like colours for values in [0, 1] (clipped), ndarray of shape (..., 3) uint8."""
    fraction = np.clip(np.nan_to_num(np.asarray(fraction, dtype=float)), 0.0, 1.0)
    position = fraction * (len(VIRIDIS) - 1)
    low = np.minimum(position.astype(int), len(VIRIDIS) - 2)
    weight = (position - low)[..., None]
    return np.rint(VIRIDIS[low] * (1 - weight) + VIRIDIS[low + 1] * weight).astype(np.uint8)


def is_cost(decision: Decision) -> bool:
    """An MPPI cycle: ``total`` and ``weighted`` are costs (lower is better)."""
    return getattr(decision, "objective", "score") == "cost"


def quantities(decision: Decision) -> list[str]:
    """What the candidates can be coloured by: "total", "rejected_by", then every term key;
    for an MPPI cycle "softmax" (each sample's weight in the mean), "total", then every
    critic (MPPI has no admissibility mask, so no "rejected_by")."""
    if is_cost(decision):
        return ["softmax", "total", *decision.term_keys]
    return ["total", "rejected_by", *decision.term_keys]


def _mppi_colors(decision: Decision, quantity: str, kind: str) -> Coloring:
    """An MPPI cycle's samples by softmax weight (log scale: the weights span decades) or by
    a cost (the total, or a critic's raw / weighted value): bright = more weight / less cost."""
    if quantity == "softmax":
        weights = np.asarray(decision.softmax, dtype=float)
        values = np.log10(np.maximum(weights, 1e-300))
        label, better = "softmax weight (log10)", "higher: more weight in the mean"
    elif quantity == "total":
        values, label, better = -decision.total, "total cost", "lower is better"
    elif quantity in decision.raw:
        if kind not in VALUE_KINDS:
            raise ValueError(f"value kind {kind!r}; known: {', '.join(VALUE_KINDS)}")
        values = -getattr(decision, "raw" if kind == "raw" else "weighted")[quantity]
        label = f"{quantity} ({'raw' if kind == 'raw' else 'cost'})"
        better = "lower is better"
    else:
        raise ValueError(f"cannot colour by {quantity!r}; known: "
                         f"{', '.join(quantities(decision))}")
    everyone = np.ones(len(values), bool)
    score, low, high = _scaled(values, everyone)
    if quantity != "softmax":  # the legend in the cost's own sign
        low, high = -high, -low
    legend = _html(f"<b>{label}</b> over the {len(values)} samples ({better}):<br/>"
                   f"{swatch(colormap(0.0))} <b>{_number(high if quantity != 'softmax' else low)}"
                   f"</b> → {swatch(colormap(1.0))} <b>"
                   f"{_number(low if quantity != 'softmax' else high)}</b><br/>"
                   "white: the sample of largest weight; orange: the optimal (weighted-mean) "
                   "sequence, whose first control is the command")
    return Coloring(colormap(score), score, low, high, label, legend)


@dataclass(frozen=True)
class Coloring:
    """Candidate colours of one cycle and their legend.

    Attributes
    ----------
    colors : ndarray of shape (K, 3), uint8
    score : ndarray of shape (K,), the coloured value scaled to [0, 1] (0 for inadmissible);
        the lift-by-score option raises each rollout by ``score * scale``
    low, high : float, the value range the colour scale spans (over admissible candidates)
    label : str, e.g. "total" or "path_adherence (weighted)"
    legend : str, markdown
    """

    colors: np.ndarray
    score: np.ndarray
    low: float
    high: float
    label: str
    legend: str


def candidate_colors(decision: Decision, quantity: str = "total",
                     kind: str = "weighted") -> Coloring:
    """Colour every candidate of ``decision`` by one quantity.

    Parameters
    ----------
    decision : Decision
    quantity : str
        "total", "rejected_by" (one colour per constraint of the decision,
        plus admissible) or a term key present in the decision.
    kind : str
        For a term: "raw", "normalised" or "weighted" (ignored otherwise).

    Returns
    -------
    Coloring
        Values are mapped to the colour scale over the admissible candidates
        (the set the planner normalises and chooses over); inadmissible
        candidates are grey. With no admissible candidate, over all of them.

    Raises
    ------
    ValueError
        Unknown quantity or kind.
    """
    if is_cost(decision):
        return _mppi_colors(decision, quantity, kind)
    count = len(decision.controls)
    admissible = decision.admissible
    if quantity == "rejected_by":
        colors = np.empty((count, 3), dtype=np.uint8)
        colors[admissible] = CONSTRAINT_COLORS["admissible"]
        lines = []
        for name in ("admissible", *decision.constraints):
            mask = admissible if name == "admissible" else decision.rejected_by == name
            colors[mask] = CONSTRAINT_COLORS[name]
            lines.append(f"{swatch(CONSTRAINT_COLORS[name])} <b>{name}</b>: {int(mask.sum())}")
        score = _scaled(decision.total, admissible)[0]
        return Coloring(colors, score, 0.0, 1.0, "rejected_by", _html(
            "Candidates by the first constraint that rejected them (lift uses the total): "
            + ", ".join(lines)))  # one paragraph: the Window tab still fits one screen
    if quantity == "total":
        values, label = decision.total, "total"
    elif quantity in decision.raw:
        if kind not in VALUE_KINDS:
            raise ValueError(f"value kind {kind!r}; known: {', '.join(VALUE_KINDS)}")
        values = getattr(decision, kind)[quantity]
        label = f"{quantity} ({kind})"
    else:
        raise ValueError(f"cannot colour by {quantity!r}; known: "
                         f"{', '.join(quantities(decision))}")
    score, low, high = _scaled(values, admissible)
    colors = colormap(score)
    reference = admissible if admissible.any() else np.ones(count, bool)
    colors[~reference] = INADMISSIBLE_GREY
    unit = TERMS[quantity].unit if quantity in TERMS and kind == "raw" else ""
    legend = _html(f"<b>{label}</b> over the {int(reference.sum())} admissible candidates "
                   f"(higher is better):<br/>{swatch(colormap(0.0))} <b>{_number(low)}</b> {unit}"
                   f" → {swatch(colormap(1.0))} <b>{_number(high)}</b> {unit}<br/>"
                   f"{swatch(INADMISSIBLE_GREY)} inadmissible: {int((~reference).sum())}")
    return Coloring(colors, np.where(reference, score, 0.0), low, high, label, legend)


def _scaled(values: np.ndarray, admissible: np.ndarray) -> tuple[np.ndarray, float, float]:
    reference = values[admissible] if admissible.any() else values
    finite = reference[np.isfinite(reference)]
    if finite.size == 0:
        return np.zeros_like(values), 0.0, 0.0
    low, high = float(finite.min()), float(finite.max())
    span = high - low
    if span <= 1e-12 * max(1.0, abs(high)):
        return np.full(values.shape, 0.5), low, high
    return np.clip((values - low) / span, 0.0, 1.0), low, high


def swatch(color: Any) -> str:
    """An HTML square of an RGB colour (0..255), outlined in black (a white one shows)."""
    r, g, b = (int(c) for c in np.asarray(color).ravel()[:3])
    return (f'<span style="display:inline-block;width:0.8em;height:0.8em;'
            f'background:rgb({r},{g},{b});border:1px solid #000;vertical-align:-1px">'
            '</span>')


def _html(body: str) -> str:
    return f'<div style="font-size:0.85em;line-height:1.5">{body}</div>'


def _number(value: float, digits: int = 4) -> str:
    """Compact number: ``digits`` significant digits, no negative zero."""
    return f"{float(value) + 0.0:.{digits}g}"


def colorbar(width: int = 256, height: int = 14) -> np.ndarray:
    """The colour scale, low (left) to high (right), ndarray of shape (height, width, 3) uint8."""
    return np.repeat(colormap(np.linspace(0.0, 1.0, width))[None], height, axis=0)


def segments(rollouts: np.ndarray, *, lift: np.ndarray | float = 0.0,
             height: float = 0.03) -> np.ndarray:
    """Line segments of every rollout step, for one ``add_line_segments`` call.

    Parameters
    ----------
    rollouts : ndarray of shape (K, N+1, 5)
    lift : float or ndarray of shape (K,)
        Extra height of each rollout, m (lift-by-score: score × scale).
    height : float
        Base height above the ground, m.

    Returns
    -------
    ndarray of shape (K*N, 2, 3), float32: segment k*N + i joins rollout k's
    points i and i+1.
    """
    count, points, _ = rollouts.shape
    z = np.broadcast_to(np.asarray(lift, dtype=float) + height, (count,))
    xyz = np.empty((count, points, 3), dtype=np.float32)
    xyz[:, :, :2] = rollouts[:, :, :2]
    xyz[:, :, 2] = z[:, None]
    out = np.stack([xyz[:, :-1], xyz[:, 1:]], axis=2)  # (K, N, 2, 3)
    return out.reshape(-1, 2, 3)


def segment_colors(colors: np.ndarray, steps: int) -> np.ndarray:
    """Per-candidate colours (K, 3) repeated for each of its N segments: (K*N, 2, 3) uint8."""
    colors = np.asarray(colors, dtype=np.uint8)
    return np.repeat(colors[:, None, None, :], steps, axis=1).repeat(2, axis=2).reshape(-1, 2, 3)


def speed_colors(states: np.ndarray, v_max: float) -> np.ndarray:
    """Colour of each executed segment by its speed, (T, 2, 3) uint8 over [0, v_max] m/s."""
    speed = np.asarray(states)[1:, 3]
    colors = colormap(np.abs(speed) / max(float(v_max), 1e-9))
    return np.repeat(colors[:, None, :], 2, axis=1)


def raw_text(key: str, value: float) -> str:
    """A raw term value people can read: G_att = -exp(α·d) as "−e^x" (x = α·d, the exponent,
    to 4 decimals so two candidates' values can be told apart),
    very large or very small magnitudes in scientific notation, else 4 significant digits."""
    value = float(value)
    if key == "goal_attraction" and value < 0:  # exponents differ in the 3rd decimal
        return f"−e^{np.log(-value):.4f}"
    if value != 0 and not 1e-3 <= abs(value) < 1e5:
        return f"{value:.2e}"
    return _number(value)


def breakdown_table(decision: Decision, *, pinned: int | None = None,
                    margins: dict[str, dict[str, Any]] | None = None) -> str:
    """HTML: the chosen candidate's per-term weight / normalised / contribution / raw, then the
    pinned candidate's (default the runner-up's) with Δ = its contribution − the chosen's.

    A rejected pinned candidate shows the constraint that rejected it and, given
    ``margins`` (:func:`mcdwa.dwa.margins.constraint_margins`), by how much each
    constraint is kept or broken.
    """
    if getattr(decision, "objective", "") == "cost":
        return mppi_breakdown_table(decision, pinned=pinned)
    if decision.best < 0 and pinned is None:
        rejected = decision.to_dict()["rejected_counts"]
        reasons = ", ".join(f"{k} {v}" for k, v in rejected.items() if v)
        return _html(f"<b>No admissible candidate</b> ({reasons}). Fallback command "
                     f"v = {decision.command[0]:.3f} m/s, ω = {decision.command[1]:.3f} rad/s.")
    cell = 'style="padding:0 4px;text-align:right;line-height:1.25"'  # Inspect fits a screen

    def table(index: int, title: str, reference: int | None) -> str:
        v, w = decision.controls[index]
        state = ("" if decision.admissible[index]
                 else f', <b style="color:#c00">rejected by {decision.rejected_by[index]}</b>')
        head = (f"<b>{title}</b> #{index}: v {v:.3f} m/s, ω {w:+.3f} rad/s, "
                f"total <b>{_number(decision.total[index])}</b>{state}")
        names = ["term", "weight", "norm", "contrib", "raw"] + (["Δ"] if reference is not None
                                                               else [])
        rows = ["<tr>" + "".join(f"<th {cell}>{n}</th>" for n in names) + "</tr>"]
        other = decision.breakdown(reference) if reference is not None else None
        for key, row in decision.breakdown(index).items():
            values = [key, _number(row["weight"], 3), f"{row['normalised'] + 0.0:.3f}",
                      f"{row['weighted'] + 0.0:.3f}", raw_text(key, row["raw"])]
            if other is not None:
                values.append(f"{row['weighted'] - other[key]['weighted'] + 0.0:+.3f}")
            rows.append("<tr>" + "".join(f"<td {cell}>{v}</td>" for v in values) + "</tr>")
        return (_html(head) + '<table style="border-collapse:collapse;font-size:0.75em;'
                f'margin-bottom:3px">{"".join(rows)}</table>')

    out = table(decision.best, "chosen", None) if decision.best >= 0 else _html(
        "<b>No admissible candidate</b>: no chosen one to compare with.")
    second = pinned if pinned is not None else decision.runner_up
    if second is not None and second >= 0 and second != decision.best:
        title = "pinned" if pinned is not None else "runner-up"
        out += table(second, title, decision.best if decision.best >= 0 else None)
        if margins:
            out += margins_table(margins)
    return out


def mppi_breakdown_table(decision: Any, *, pinned: int | None = None) -> str:
    """HTML: an MPPI cycle's heaviest sample (largest softmax weight) per critic, then the
    pinned sample's (default the runner-up's) with Δ = its cost − the heaviest's.

    Per critic: weight w, cost_power p, raw (Nav2's term), cost = (w · raw)^p; then the
    control cost γ/σ² Σ u·(cv − u), the total (lower is better) and the sample's softmax
    weight exp(−(c − min c)/λ) / Σ. No normalisation and no admissibility: MPPI has
    neither (its limits are the Constraint and Cost critics' costs).
    """
    cell = 'style="padding:0 4px;text-align:right;line-height:1.25"'
    command = decision.command
    out = _html(f"<b>command</b> v {command[0]:.3f} m/s, ω {command[1]:+.3f} rad/s: the "
                "first control of the softmax-weighted mean of the samples (smoothed), not "
                f"one sample's; weights = softmax(−(c − min c)/λ), λ = "
                f"{decision.temperature:.3g}. Costs: lower is better.")
    order = np.argsort(-np.asarray(decision.softmax), kind="stable")
    rank = np.empty(len(order), int)
    rank[order] = np.arange(1, len(order) + 1)

    def table(index: int, title: str, reference: int | None) -> str:
        v, w = decision.controls[index]
        collided = (', <b style="color:#c00">in collision</b>'
                    if len(decision.collided) > index and decision.collided[index] else "")
        head = (f"<b>{title}</b> #{index}: first control v {v:.3f} m/s, ω {w:+.3f} rad/s, "
                f"total cost <b>{raw_text('', decision.total[index])}</b>, softmax weight "
                f"<b>{decision.softmax[index]:.3g}</b> (rank {rank[index]} of "
                f"{len(rank)}){collided}")
        names = ["critic", "weight", "power", "raw", "cost"] + (["Δ"] if reference is not None
                                                                else [])
        rows = ["<tr>" + "".join(f"<th {cell}>{n}</th>" for n in names) + "</tr>"]

        def row(values: list[str], key: Any) -> str:
            if reference is not None:
                values.append(f"{float(key[index] - key[reference]) + 0.0:+.4g}")
            return "<tr>" + "".join(f"<td {cell}>{v}</td>" for v in values) + "</tr>"

        for key in decision.raw:
            rows.append(row([key, _number(decision.weights[key], 3),
                             str(decision.powers.get(key, "?")),
                             raw_text(key, decision.raw[key][index]),
                             raw_text(key, decision.weighted[key][index])],
                            decision.weighted[key]))
        rows.append(row(["control cost", "γ/σ²", "1", "—",
                         raw_text("", decision.control_costs[index])], decision.control_costs))
        rows.append(row(["<b>total</b>", "", "", "", raw_text("", decision.total[index])],
                        decision.total))
        rows.append(row(["softmax weight", "", "", "", f"{decision.softmax[index]:.3g}"],
                        decision.softmax))
        return (_html(head) + '<table style="border-collapse:collapse;font-size:0.75em;'
                f'margin-bottom:3px">{"".join(rows)}</table>')

    if len(decision.controls) == 0:
        return out
    out += table(decision.best, "heaviest", None)
    second = pinned if pinned is not None else decision.runner_up
    if second is not None and 0 <= second < len(decision.controls) and second != decision.best:
        out += table(second, "pinned" if pinned is not None else "runner-up", decision.best)
    return out


def margins_table(margins: dict[str, dict[str, Any]]) -> str:
    """HTML, one compact line: each constraint's margin (positive = room to spare, negative =
    broken by), the broken ones in red."""
    items = []
    for name, m in margins.items():
        if not np.isfinite(m["margin"]):
            continue
        margin = 0.0 if abs(m["margin"]) < 1e-9 else m["margin"]  # round-off at the limit
        text = f"{name} {margin + 0.0:+.3g} {m['unit']}"
        items.append(text if m["satisfied"] else f'<b style="color:#c00">{text} broken</b>')
    return _html("Margins (negative = broken by): " + ", ".join(items))


def sensitivity_table(table: dict[str, Any], *, objective: str = "") -> str:
    """HTML of :func:`mcdwa.dwa.sensitivity.weight_sensitivity`: per weight, the nearest
    weight below and above at which the choice changes, and to which candidate
    (``objective`` "cost": an MPPI cycle, where the choice is the cheapest sample)."""
    if not table:
        return _html("No choice to be sensitive about (fewer than two admissible candidates).")
    cell = 'style="padding:1px 5px;text-align:right"'
    rows = [f"<tr><th {cell}>weight</th><th {cell}>now</th><th {cell}>down to</th>"
            f"<th {cell}>up to</th></tr>"]

    def entry(item: dict[str, Any] | None) -> str:
        return "—" if item is None else f"{item['weight']:.3g} → #{item['candidate']}"

    for key, row in table.items():
        rows.append(f"<tr><td {cell}>{key}</td><td {cell}>{row['weight']:.3g}</td>"
                    f"<td {cell}>{entry(row['decrease'])}</td>"
                    f"<td {cell}>{entry(row['increase'])}</td></tr>")
    intro = ("Smallest change of one weight that changes the cheapest sample (exact: "
             "each cost is linear in weight^power), and the sample that takes over; the "
             "command, a weighted mean, moves with every weight:" if objective == "cost" else
             "Smallest change of one weight that changes the choice (exact: the total "
             "is linear in each weight), and the candidate that takes over:")
    return (_html(intro) +
            '<table style="border-collapse:collapse;font-size:0.8em">'
            f'{"".join(rows)}</table>')


def vspace_caption(decision: Any, stage: int = 0, label: str = "total") -> str:
    """HTML legend of the (v, ω) image at explain ``stage`` (0 = off): axes, what the
    cells' colours mean (``label``: what the rollouts are coloured by), counts per
    constraint (from stage 5 on, when the constraints are applied)."""
    if getattr(decision, "objective", "") == "cost":
        return mppi_vspace_caption(decision, stage, label)
    window = decision.window
    admissible = swatch(CONSTRAINT_COLORS["admissible"])
    cells = ("no cells until stage 4" if 1 <= stage <= 3 else
             "cells in one colour (the rollouts stage)" if stage == 4 else
             f"cells by the constraint that rejected them, {admissible} admissible"
             if stage == 5 or label == "rejected_by" else
             f"admissible cells coloured like the rollouts, by {label} (low → high)")
    counts = decision.to_dict()["rejected_counts"]
    marks = " ".join(f"{swatch(CONSTRAINT_COLORS[name])} {name} {counts[name]}"
                     for name in decision.constraints)
    rejected = f"; rejected: {marks}" if stage == 0 or stage >= 5 else ""
    return ('<div style="font-size:0.8em;line-height:1.5">'
            f"Window: v {window.v_lo:.2f} → {window.v_hi:.2f} m/s, "
            f"ω {window.yaw_rate_lo:.2f} → {window.yaw_rate_hi:.2f} rad/s (ω > 0 turns "
            "left). "
            f"{cells[0].upper() + cells[1:]}{rejected}<br/>"
            f"{swatch(CHOSEN_COLOR)} chosen (white, black outline) {swatch(RUNNER_UP_COLOR)} "
            f"runner-up {swatch(PINNED_COLOR)} pinned</div>")


def metrics_table(metrics: dict[str, dict]) -> str:
    """HTML table of TS, PL, MSD, PC and outcome per robot (first = main, then ghosts)."""
    cell = 'style="padding:1px 5px;text-align:right"'
    names = ("robot", "TS", "PL m", "MSD m", "PC 1/m", "outcome")
    rows = ["<tr>" + "".join(f"<th {cell}>{n}</th>" for n in names) + "</tr>"]
    for name, m in metrics.items():
        robot = f"{swatch(m['color'])} {name}" if "color" in m else name
        values = (robot, m["TS"], f"{m['PL']:.2f}", f"{m['MSD']:.3f}", f"{m['PC']:.3f}",
                  m["outcome"])
        rows.append("<tr>" + "".join(f"<td {cell}>{v}</td>" for v in values) + "</tr>")
    return ('<table style="border-collapse:collapse;font-size:0.85em">'
            f"{''.join(rows)}</table>")


def mppi_vspace_caption(decision: Any, stage: int = 0, label: str = "softmax") -> str:
    """HTML legend of an MPPI cycle's (v, ω) figure (:func:`app.viewer.figures.mppi_figure`):
    how it sampled (warm start, σ, the acceleration box) and what the dots are."""
    window = decision.window
    controls = np.asarray(decision.controls, float)
    count = len(controls)
    steps = decision.sequences.shape[1] if decision.sequences.ndim == 3 else 0
    warm = np.asarray(decision.warm_start, float)
    centre = f"({warm[0, 0]:.2f} m/s, {warm[0, 1]:+.2f} rad/s)" if len(warm) else "(0, 0)"
    sigma_v, sigma_w = (float(x) for x in decision.noise_std)
    on_edge = int((np.isclose(controls[:, 0], window.v_lo) | np.isclose(controls[:, 0], window.v_hi)
                   | np.isclose(controls[:, 1], window.yaw_rate_lo)
                   | np.isclose(controls[:, 1], window.yaw_rate_hi)).sum()) if count else 0
    dots = ("no dots until stage 3" if 1 <= stage <= 2 else
            "dots in grey (the samples stage)" if stage in (3, 4) else
            f"dots coloured like the rollouts, by {label} (bright: more weight or less cost)")
    return ('<div style="font-size:0.8em;line-height:1.5">'
            f"MPPI samples, not a grid: {count} sequences of {steps} controls = the warm "
            f"start (last cycle's sequence shifted) + noise N(0, σ), σ_v {sigma_v:.3g} m/s, "
            f"σ_ω {sigma_w:.3g} rad/s, around its first control {centre} (◇, ellipses 1σ, "
            "2σ), clipped to the limits (grey box), then each step to one model_dt of "
            f"acceleration: the first controls to v {window.v_lo:.2f} → {window.v_hi:.2f} "
            f"m/s, ω {window.yaw_rate_lo:.2f} → {window.yaw_rate_hi:.2f} rad/s (dashed; "
            f"{on_edge} of {count} first controls on its edge). Each dot is a sample's first "
            f"control: {dots}. No mask: limits and obstacles are costs.<br/>"
            f"{swatch(CHOSEN_COLOR)} largest weight ○ the command (weighted mean, smoothed) "
            f"{swatch(PINNED_COLOR)} pinned</div>")
