"""The velocity-space figure (Fox 1997, Fig. 4) drawn live with numpy and Pillow, no viser.

The full (v, ω) space V_s (the robot's limits) with ticks and units; the sampled
cells of the dynamic window coloured like the candidates (admissible by total,
rejected by the constraint that rejected them: braking marks the part outside V_a);
the one-period window V_d (dashed) and, with ramped rollouts, the horizon-wide box
the candidates were sampled from (solid); the current (v, ω) as a cross; the
chosen cell outlined in black and a pinned one in magenta.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from mcdwa import Decision

from .colours import CHOSEN_COLOR, CONSTRAINT_COLORS, RUNNER_UP_COLOR, candidate_colors

PIN_RGB = (230, 0, 200)
VA_RGB = (0, 140, 60)  # the outline of V_a (the braking-safe cells)
VD_RGB = (0, 90, 200)
BACKGROUND = (250, 250, 250)
VS_FILL = (232, 236, 242)
#: stages of the explain mode that draw the figure (1 V_s, 2 + V_d, 3 + samples, 5+ colours)
FULL = 9


def nice_ticks(low: float, high: float, count: int = 5) -> np.ndarray:
    """Round tick values covering [low, high] (about ``count`` of them)."""
    span = max(high - low, 1e-9)
    raw = span / max(count - 1, 1)
    magnitude = 10.0 ** np.floor(np.log10(raw))
    step = min((m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw),
               default=10 * magnitude)
    first = np.ceil(low / step - 1e-9) * step
    return np.arange(first, high + 1e-9 * span, step)


MARGINS = (52, 12, 18, 38)  # left, right, top (the outlines' key), bottom, pixels
FIGURE_SIZE = (380, 300)  # width, height, pixels


@dataclass(frozen=True)
class FigureAxes:
    """Where (ω, v) lands in a figure image: ω along the columns, v up the rows.

    Attributes
    ----------
    limits : (ω_lo, ω_hi, v_lo, v_hi), rad/s and m/s, the part of the space on the axes
    size : (width, height), pixels
    """

    limits: tuple[float, float, float, float]
    size: tuple[int, int] = FIGURE_SIZE

    @property
    def _frame(self) -> tuple[float, float, float, float, float, float, float, float]:
        """(left, top, plot width, plot height, ω at the left, ω at the right, v at the
        bottom, v at the top): the limits padded 4 % each way."""
        left, right, top, bottom = MARGINS
        w_lo, w_hi, v_lo, v_hi = self.limits
        pad_w, pad_v = 0.04 * (w_hi - w_lo), 0.04 * max(v_hi - v_lo, 1e-6)
        return (left, top, self.size[0] - left - right, self.size[1] - top - bottom,
                w_lo - pad_w, w_hi + pad_w, v_lo - pad_v, v_hi + pad_v)

    def pixel(self, yaw_rate: Any, v: Any) -> tuple[Any, Any]:
        """(column, row) of (ω, v); array-like in, same shape out (floats, pixel units)."""
        left, top, plot_w, plot_h, x0, x1, y0, y1 = self._frame
        return (left + (np.asarray(yaw_rate) - x0) / (x1 - x0) * plot_w,
                top + (y1 - np.asarray(v)) / (y1 - y0) * plot_h)

    def velocity(self, column: Any, row: Any) -> tuple[Any, Any]:
        """(ω, v) at pixel (column, row): the inverse of :meth:`pixel`."""
        left, top, plot_w, plot_h, x0, x1, y0, y1 = self._frame
        return (x0 + (np.asarray(column) - left) / plot_w * (x1 - x0),
                y1 - (np.asarray(row) - top) / plot_h * (y1 - y0))


def figure_axes(decision: Decision, params: Any, state: np.ndarray, *, zoom: bool = False,
                size: tuple[int, int] = FIGURE_SIZE) -> FigureAxes:
    """The axes of :func:`velocity_space_figure` for these arguments: all of V_s, or the
    dynamic window (:func:`zoom_limits`) with ``zoom``."""
    limits = (zoom_limits(decision, params, state) if zoom else
              (params.yaw_rate_min, params.yaw_rate_max, params.v_min, params.v_max))
    return FigureAxes(tuple(float(x) for x in limits), size)


def _sample_index(value: Any, lo: float, hi: float, count: int, limit_lo: float,
                  limit_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The sample of the axis ``count`` samples over [lo, hi] (linspace) nearest ``value``,
    and whether ``value`` lies on that sample's cell (the half-way lines between samples,
    half a step beyond the ends, cut to the limits [limit_lo, limit_hi]; one sample's
    cell is the span widened by 2 % of the limits).

    Returns
    -------
    index : ndarray of int, same shape as ``value``, in [0, count - 1]
    inside : ndarray of bool, same shape
    """
    value = np.asarray(value, float)
    step = (hi - lo) / max(count - 1, 1)
    half = step / 2 if count > 1 else 0.02 * (limit_hi - limit_lo)
    index = np.rint((value - lo) / step) if count > 1 else np.zeros(value.shape)
    inside = ((value >= lo - half) & (value <= hi + half)
              & (value >= limit_lo) & (value <= limit_hi))
    return np.clip(index, 0, count - 1).astype(int), inside


def cell_at(decision: Decision, params: Any, axes: FigureAxes, column: float, row: float, *,
            v_samples: int | None = None, yaw_rate_samples: int | None = None) -> int | None:
    """The candidate whose cell :func:`velocity_space_figure` paints at pixel (column, row)
    of a figure with these ``axes``, or None (no cell there, or the candidates are not one
    ``v_samples`` x ``yaw_rate_samples`` grid). Sampling defaults: ``params``' own. An MPPI
    cycle: the sample whose first-control dot is nearest, within 3 pixels."""
    if is_mppi(decision):  # no cells: the sample whose dot is within 3 pixels, nearest
        x, y = axes.pixel(decision.controls[:, 1], decision.controls[:, 0])
        gap = np.hypot(x - column, y - row)
        nearest = int(np.argmin(gap)) if len(gap) else -1
        return nearest if nearest >= 0 and gap[nearest] <= 3.0 else None
    n_v = v_samples or params.v_samples
    n_w = yaw_rate_samples or params.yaw_rate_samples
    if len(decision.controls) != n_v * n_w or n_v < 1 or n_w < 1:
        return None
    window = decision.window
    yaw_rate, v = axes.velocity(column, row)
    j, inside_w = _sample_index(yaw_rate, window.yaw_rate_lo, window.yaw_rate_hi, n_w,
                                params.yaw_rate_min, params.yaw_rate_max)
    i, inside_v = _sample_index(v, window.v_lo, window.v_hi, n_v, params.v_min, params.v_max)
    left, right, top, bottom = MARGINS
    width, height = axes.size
    on_plot = left <= column <= width - right and top <= row <= height - bottom
    return int(i * n_w + j) if inside_w and inside_v and on_plot else None


def velocity_space_figure(decision: Decision, params: Any, state: np.ndarray, *,
                          pinned: int | None = None, stage: int = FULL,
                          v_samples: int | None = None, yaw_rate_samples: int | None = None,
                          size: tuple[int, int] = FIGURE_SIZE,
                          zoom: bool = False, coloring: Any = None) -> np.ndarray:
    """Fox's figure of one cycle as an RGB image.

    Parameters
    ----------
    decision : Decision
    params : Params of the cycle (limits, accelerations, Δt, rollout model)
    state : ndarray of shape (5,), the cycle's [x, y, yaw, v, yaw_rate]
    pinned : int, optional
        Candidate index outlined in magenta.
    stage : int
        Explain-mode stage: 1 V_s only, 2 adds V_d, 3 the samples as dots, 4 and up the
        coloured cells (5: by constraint; 6..9 as the scene), 9 the chosen cell.
    v_samples, yaw_rate_samples : int, optional
        The sampling grid; default ``params``' own (cells are drawn only when
        K = v_samples * yaw_rate_samples).
    size : (width, height), pixels
    zoom : bool
        Axes on the dynamic window (:func:`zoom_limits`) instead of all of V_s: a
        one-period window of classic DWA is a few pixels wide otherwise.
    coloring : Coloring, optional
        The rollouts' colouring (Window → colour by): the cells get the same colours
        from stage 6 on (default: by total, rejected cells by their constraint).

    Returns
    -------
    ndarray of shape (height, width, 3), uint8
        Pixel (column, row) of (ω, v) as :func:`figure_axes` says; :func:`cell_at`
        names the candidate painted at a pixel.
    """
    if is_mppi(decision):  # no grid and no mask: the sample cloud (mppi_figure)
        return mppi_figure(decision, params, state, pinned=pinned, stage=stage, size=size,
                           zoom=zoom, coloring=coloring)
    width, height = size
    w_lo, w_hi = params.yaw_rate_min, params.yaw_rate_max  # V_s
    v_lo, v_hi = params.v_min, params.v_max
    axes = figure_axes(decision, params, state, zoom=zoom, size=size)

    def px(w: Any) -> Any:
        return axes.pixel(w, 0.0)[0]

    def py(v: Any) -> Any:
        return axes.pixel(0.0, v)[1]

    image = _axes(*axes.limits, width, height).copy()  # V_s (or its zoomed part), ticks, units
    ix0, ix1 = int(round(px(w_lo))), int(round(px(w_hi)))
    iy0, iy1 = int(round(py(v_hi))), int(round(py(v_lo)))
    n_v = v_samples or params.v_samples
    n_w = yaw_rate_samples or params.yaw_rate_samples
    controls = decision.controls
    grid_ok = len(controls) == n_v * n_w and n_v >= 1 and n_w >= 1
    if stage >= 4 and grid_ok:  # cells, vectorised over pixels: pixel -> nearest sample
        colors = _cell_colors(decision, stage, coloring)
        window = decision.window
        w_of, v_of = axes.velocity(np.arange(width), np.arange(height))
        j, inside_w = _sample_index(w_of, window.yaw_rate_lo, window.yaw_rate_hi, n_w,
                                    w_lo, w_hi)
        i, inside_v = _sample_index(v_of, window.v_lo, window.v_hi, n_v, v_lo, v_hi)
        left, right, top, bottom = MARGINS  # cells inside the plot area only (zoomed axes)
        inside_w &= (np.arange(width) >= left) & (np.arange(width) <= width - right)
        inside_v &= (np.arange(height) >= top) & (np.arange(height) <= height - bottom)
        rows, cols = np.flatnonzero(inside_v), np.flatnonzero(inside_w)
        if len(rows) and len(cols):  # the cells cover one rectangle: two gathers fill it
            grid = colors.reshape(n_v, n_w, 3)
            block = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            image[block] = grid[i[rows]][:, j[cols]]
            if stage >= 5:  # V_a: the cells braking does not reject, outlined in green
                safe = (decision.rejected_by != "braking").reshape(n_v, n_w)[i[rows]][:, j[cols]]
                edge = safe & ~(np.pad(safe, 1, constant_values=False)[:-2, 1:-1]
                                & np.pad(safe, 1, constant_values=False)[2:, 1:-1]
                                & np.pad(safe, 1, constant_values=False)[1:-1, :-2]
                                & np.pad(safe, 1, constant_values=False)[1:-1, 2:])
                if (~safe).any():
                    image[block][edge] = VA_RGB
    if stage == 3:  # one 2x2 dot per sample
        xs = np.clip(np.rint(px(controls[:, 1])).astype(int), 0, width - 2)
        ys = np.clip(np.rint(py(controls[:, 0])).astype(int), 0, height - 2)
        for dy in (0, 1):
            for dx in (0, 1):
                image[ys + dy, xs + dx] = (20, 20, 20)
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    if not zoom:
        draw.rectangle([ix0, iy0, ix1, iy1], outline=(30, 30, 30), width=1)
        _stamp(picture, (ix0 + 3, iy0 + 2), "Vs", (30, 30, 30))  # top: no cells
    v0, w0 = float(state[3]), float(state[4])
    if stage >= 2:
        one = (max(v0 - params.accel_max * params.dt, v_lo),
               min(v0 + params.accel_max * params.dt, v_hi),
               max(w0 - params.yaw_accel_max * params.dt, w_lo),
               min(w0 + params.yaw_accel_max * params.dt, w_hi))
        _dashed_box(draw, px(one[2]), py(one[1]), px(one[3]), py(one[0]), VD_RGB)
        window = decision.window
        if params.rollout_model == "ramp":  # around the sampled cells, not through them
            half_w = (window.yaw_rate_hi - window.yaw_rate_lo) / max(n_w - 1, 1) / 2
            half_v = (window.v_hi - window.v_lo) / max(n_v - 1, 1) / 2
            box = [float(px(max(window.yaw_rate_lo - half_w, w_lo))) - 2,
                   float(py(min(window.v_hi + half_v, v_hi))) - 2,
                   float(px(min(window.yaw_rate_hi + half_w, w_hi))) + 2,
                   float(py(max(window.v_lo - half_v, v_lo))) + 2]
            draw.rectangle(box, outline=VD_RGB, width=2)
        _legend(picture, ramp=params.rollout_model == "ramp",
                va=stage >= 5 and grid_ok and bool((decision.rejected_by == "braking").any()))
    if grid_ok and stage >= 4:
        for index, color in ((decision.best if stage >= 9 else -1, (0, 0, 0)),
                             (pinned if pinned is not None else -1, PIN_RGB)):
            if index is not None and 0 <= index < len(controls):
                _outline_cell(draw, decision, params, index, n_v, n_w, px, py, color)
    cx, cy = float(px(w0)), float(py(v0))
    draw.line([cx - 6, cy, cx + 6, cy], fill=(200, 0, 0), width=2)
    draw.line([cx, cy - 6, cx, cy + 6], fill=(200, 0, 0), width=2)
    return np.asarray(picture)


def zoom_limits(decision: Decision, params: Any,
                state: np.ndarray) -> tuple[float, float, float, float]:
    """(ω_lo, ω_hi, v_lo, v_hi) around the one-period window V_d (Δt) and the current
    velocity, 60 % wider each way, inside V_s: V_d fills the figure's middle, and the
    horizon-wide box of ramped rollouts runs off the axes."""
    v0, w0 = float(state[3]), float(state[4])
    w_a, w_b = w0 - params.yaw_accel_max * params.dt, w0 + params.yaw_accel_max * params.dt
    v_a, v_b = v0 - params.accel_max * params.dt, v0 + params.accel_max * params.dt
    w_a, w_b = max(w_a, params.yaw_rate_min), min(w_b, params.yaw_rate_max)
    v_a, v_b = max(v_a, params.v_min), min(v_b, params.v_max)
    pad_w, pad_v = 0.6 * max(w_b - w_a, 1e-3), 0.6 * max(v_b - v_a, 1e-3)
    return (max(w_a - pad_w, params.yaw_rate_min), min(w_b + pad_w, params.yaw_rate_max),
            max(v_a - pad_v, params.v_min), min(v_b + pad_v, params.v_max))


@functools.lru_cache(maxsize=8)
def _axes(w_lo: float, w_hi: float, v_lo: float, v_hi: float, width: int,
          height: int) -> np.ndarray:
    """The figure's static part for these limits: V_s filled, axes, ticks and units
    (text rendering is most of a figure's cost, so it is drawn once per limits)."""
    left, right, top, bottom = MARGINS
    plot_w = width - left - right
    axes = FigureAxes((w_lo, w_hi, v_lo, v_hi), (width, height))

    def px(w: Any) -> Any:
        return axes.pixel(w, 0.0)[0]

    def py(v: Any) -> Any:
        return axes.pixel(0.0, v)[1]

    image = np.empty((height, width, 3), np.uint8)
    image[:] = BACKGROUND
    image[int(round(py(v_hi))):int(round(py(v_lo))) + 1,
          int(round(px(w_lo))):int(round(px(w_hi))) + 1] = VS_FILL
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    font, omega = _font()
    draw.line([left, height - bottom, width - right, height - bottom], fill=(0, 0, 0))
    draw.line([left, top, left, height - bottom], fill=(0, 0, 0))
    for w in nice_ticks(w_lo, w_hi):
        x = float(px(w))
        draw.line([x, height - bottom, x, height - bottom + 4], fill=(0, 0, 0))
        label = f"{w + 0.0:g}"
        draw.text((x - 3 * len(label), height - bottom + 5), label, fill=(0, 0, 0), font=font)
    for v in nice_ticks(v_lo, v_hi):
        y = float(py(v))
        draw.line([left - 4, y, left, y], fill=(0, 0, 0))
        label = f"{v + 0.0:g}"
        draw.text((left - 8 - 6 * len(label), y - 6), label, fill=(0, 0, 0), font=font)
    draw.text((left + plot_w / 2 - 90, height - 16), f"{omega} [rad/s]   (+ turns left, − right)",
              fill=(0, 0, 0), font=font)
    draw.text((2, 2), "v [m/s]", fill=(0, 0, 0), font=font)
    return np.asarray(picture)


_FONT_FILE = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"


@functools.lru_cache(maxsize=1)
def _font() -> tuple[Any, str]:
    """DejaVu Sans (has ω and Δ) when installed, else Pillow's own font; and how ω is written."""
    try:
        return ImageFont.truetype(_FONT_FILE, 11), "ω"
    except OSError:
        return ImageFont.load_default(size=11), "omega"


def _cell_colors(decision: Decision, stage: int, coloring: Any = None) -> np.ndarray:
    """(K, 3) uint8: stage 4 uniform, 5 by constraint, else the rollouts' ``coloring``
    (default by total) with rejected cells in their constraint's colour; the runner-up
    cyan and the chosen white at stage 9."""
    count = len(decision.controls)
    if stage == 4:
        return np.tile(np.array([120, 140, 170], np.uint8), (count, 1))
    if stage == 5:
        colors = np.tile(np.array(CONSTRAINT_COLORS["admissible"], np.uint8), (count, 1))
    elif coloring is not None and len(coloring.colors) == count:
        colors = np.array(coloring.colors, np.uint8)
    else:
        colors = candidate_colors(decision, "total").colors.copy()
    for name in decision.constraints:
        colors[decision.rejected_by == name] = CONSTRAINT_COLORS[name]
    if stage >= 9:
        if decision.runner_up >= 0:
            colors[decision.runner_up] = RUNNER_UP_COLOR
        if decision.best >= 0:
            colors[decision.best] = CHOSEN_COLOR
    return colors


def _outline_cell(draw: ImageDraw.ImageDraw, decision: Decision, params: Any, index: int,
                  n_v: int, n_w: int, px: Any, py: Any, color: tuple[int, int, int]) -> None:
    """Outline candidate ``index``'s cell as painted (cut at the limits V_s)."""
    window = decision.window
    half_w = (window.yaw_rate_hi - window.yaw_rate_lo) / max(n_w - 1, 1) / 2
    half_v = (window.v_hi - window.v_lo) / max(n_v - 1, 1) / 2
    v, w = decision.controls[index]
    box = [float(px(max(w - half_w, params.yaw_rate_min))) - 1,
           float(py(min(v + half_v, params.v_max))) - 1,
           float(px(min(w + half_w, params.yaw_rate_max))) + 1,
           float(py(max(v - half_v, params.v_min))) + 1]
    draw.rectangle(box, outline=color, width=2)


def _legend(picture: Image.Image, *, ramp: bool, va: bool) -> None:
    """The key of the window outlines, in the figure's top margin (never over a cell)."""
    x, y = MARGINS[0], 2
    items = [("- - Vd (one Δt)", VD_RGB)] + ([("▭ Vd over T", VD_RGB)] if ramp else [])
    items += [("▭ Va (braking-safe)", VA_RGB)] if va else []
    for text, color in items:
        x += _stamp(picture, (x, y), text, color) + 12


@functools.lru_cache(maxsize=64)
def _text_mask(text: str) -> tuple[Image.Image, int]:
    """(coverage mask, advance in whole pixels) of ``text`` in the figure's font, as
    ``ImageDraw.text`` draws it at (0, 0): glyph rendering is most of a figure's cost."""
    font, _ = _font()
    _, _, right, bottom = font.getbbox(text)
    mask = Image.new("L", (int(right) + 2, int(bottom) + 2), 0)
    draw = ImageDraw.Draw(mask)
    draw.text((0, 0), text, fill=255, font=font)
    return mask, int(draw.textlength(text, font=font))


def _stamp(picture: Image.Image, xy: tuple[int, int], text: str,
           color: tuple[int, int, int]) -> int:
    """Draw ``text`` at integer pixel ``xy`` in ``color`` from its cached mask (the same
    pixels as ``ImageDraw.text``: it pastes the colour through the same mask); returns
    the text's advance, pixels."""
    mask, advance = _text_mask(text)
    x, y = int(xy[0]), int(xy[1])
    picture.paste(color, (x, y, x + mask.width, y + mask.height), mask)
    return advance


def _label(draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str,
           color: tuple[int, int, int], font: Any) -> None:
    """Text with a light halo, legible over the coloured cells."""
    draw.text(xy, text, fill=color, font=font, stroke_width=2, stroke_fill=BACKGROUND)


def _dashed_box(draw: ImageDraw.ImageDraw, x0: float, y0: float, x1: float, y1: float,
                color: tuple[int, int, int], dash: float = 5.0) -> None:
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                 ((x0, y1), (x0, y0))):
        length = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        pieces = max(1, int(length // (2 * dash)))
        for k in range(pieces):
            s, e = (2 * k) / (2 * pieces), (2 * k + 1) / (2 * pieces)
            draw.line([a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s,
                       a[0] + (b[0] - a[0]) * e, a[1] + (b[1] - a[1]) * e], fill=color, width=2)


# ------------------------------------------------------------------ MPPI (issue 20)
NOISE_RGB = (150, 60, 190)  # the warm start's first control and its noise ellipses
COMMAND_RGB = (0, 0, 0)


def is_mppi(decision: Any) -> bool:
    """Whether a decision is an MPPI cycle (costs, lower is better; a sample cloud)."""
    return getattr(decision, "objective", "") == "cost"


def mppi_figure(decision: Any, params: Any, state: np.ndarray, *, pinned: int | None = None,
                stage: int = 9, size: tuple[int, int] = FIGURE_SIZE, zoom: bool = False,
                coloring: Any = None) -> np.ndarray:
    """The (v, ω) figure of an MPPI cycle: what it sampled, not a grid.

    V_s (the limits, grey); from stage 2 the box one model_dt of acceleration allows from
    the current (v, ω) (dashed: every sample's first control is clamped into it) and the
    sampling distribution's centre, the warm start's first control, with its 1σ and 2σ
    ellipses (σ = vx_std, wz_std); from stage 3 every sample's first control as a dot
    (grey; coloured like the rollouts from stage 5, the heaviest drawn last); at stage 9
    the sample of largest weight (white, black outline) and the command, the first
    control of the new sequence (black ring); a pinned sample in magenta; the current
    (v, ω) as a red cross. Axes: all of V_s, or with ``zoom`` the acceleration box
    (:func:`figure_axes`: where every first control lies; the ellipses are cut at the
    plot's edge).

    Returns
    -------
    ndarray of shape (height, width, 3), uint8
    """
    width, height = size
    axes = figure_axes(decision, params, state, zoom=zoom, size=size)
    base = _axes(*axes.limits, width, height)
    picture = Image.fromarray(base.copy())
    draw = ImageDraw.Draw(picture)
    font, _ = _font()

    def point(w: float, v: float) -> tuple[float, float]:
        column, row = axes.pixel(w, v)
        return float(column), float(row)

    if not zoom:
        x0, y0 = point(params.yaw_rate_min, params.v_max)
        x1, y1 = point(params.yaw_rate_max, params.v_min)
        draw.rectangle([x0, y0, x1, y1], outline=(30, 30, 30), width=1)
        draw.text((x0 + 3, y0 + 2), "Vs", fill=(30, 30, 30), font=font)
    if stage >= 2:  # the sampling distribution, under the dots
        window = decision.window
        a, b = point(window.yaw_rate_lo, window.v_hi), point(window.yaw_rate_hi, window.v_lo)
        _dashed_box(draw, a[0], a[1], b[0], b[1], VD_RGB)
        warm = np.asarray(decision.warm_start, float)
        if len(warm):
            v_c, w_c = float(warm[0, 0]), float(warm[0, 1])
            sigma_v, sigma_w = (float(x) for x in decision.noise_std)
            for k in (1.0, 2.0):
                a = point(w_c - k * sigma_w, v_c + k * sigma_v)
                b = point(w_c + k * sigma_w, v_c - k * sigma_v)
                draw.ellipse([a[0], a[1], b[0], b[1]], outline=NOISE_RGB, width=1)
            cx, cy = point(w_c, v_c)
            draw.polygon([(cx, cy - 5), (cx + 5, cy), (cx, cy + 5), (cx - 5, cy)],
                         outline=NOISE_RGB, fill=NOISE_RGB)
        image = np.array(picture)  # the ellipses cut at the plot's edge: margins as drawn
        left, right, top, bottom = MARGINS
        plot = np.zeros((height, width), bool)
        plot[top:height - bottom + 1, left + 1:width - right + 1] = True
        image[~plot] = base[~plot]
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture)
        x, y = MARGINS[0], 2
        for text, color in (("- - one Δt of accel.", VD_RGB),
                            ("◇ warm start ± σ, 2σ", NOISE_RGB), ("○ command", COMMAND_RGB)):
            draw.text((x, y), text, fill=color, font=font)
            x += int(draw.textlength(text, font=font)) + 10
    controls = np.asarray(decision.controls, float)
    if stage >= 3 and len(controls):  # one 2x2 dot per sample's first control
        image = np.array(picture)
        if stage >= 5 and coloring is not None and len(coloring.colors) == len(controls):
            colors = np.asarray(coloring.colors, np.uint8)
            order = np.argsort(coloring.score, kind="stable")  # the best on top
        else:
            colors = np.tile(np.array([90, 90, 90], np.uint8), (len(controls), 1))
            order = np.arange(len(controls))
        column, row = axes.pixel(controls[order, 1], controls[order, 0])
        xs = np.clip(np.rint(column).astype(int), 0, width - 2)
        ys = np.clip(np.rint(row).astype(int), 0, height - 2)
        for dy in (0, 1):
            for dx in (0, 1):
                image[ys + dy, xs + dx] = colors[order]
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture)
    for index, color in ((decision.best if stage >= 9 else -1, CHOSEN_COLOR),
                         (pinned if pinned is not None else -1, PIN_RGB)):
        if index is not None and 0 <= index < len(controls):
            cx, cy = point(controls[index, 1], controls[index, 0])
            draw.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], fill=color, outline=(0, 0, 0))
    if stage >= 9:
        cx, cy = point(float(decision.command[1]), float(decision.command[0]))
        draw.ellipse([cx - 6, cy - 6, cx + 6, cy + 6], outline=COMMAND_RGB, width=2)
    cx, cy = point(float(state[4]), float(state[3]))
    draw.line([cx - 6, cy, cx + 6, cy], fill=(200, 0, 0), width=2)
    draw.line([cx, cy - 6, cx, cy + 6], fill=(200, 0, 0), width=2)
    return np.asarray(picture)
