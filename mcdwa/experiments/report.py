"""Benchmark report: ``report.md`` with the aggregate tables and PNG figures (matplotlib).

Figures, in the style of the paper's Figures 1-2:

- ``paths_<map>.png`` for each chosen map (default: the first map of every
  category): the map, the A* global path (dashed), each planner's executed
  path in its own colour, a marker where it ended (x = collision, square =
  stuck, triangle = step limit, nothing extra at the goal), the start (circle)
  and the goal (star); moving obstacles' tracks in light grey.
- ``metrics.png``: MSD, PL, PC, PC_eq12 and TS per planner across maps: every
  simulated episode as a point (filled = reached the goal, hollow = did not),
  a box over the successful ones.
- ``outcomes.png``: per planner, the share of goal / collision / stuck /
  step limit / no path / error.

matplotlib is imported only inside these functions, with the Agg backend;
``pip install 'mcdwa[report]'`` installs it.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mcdwa.experiments.bench import BenchResult, Trajectory, map_category
from mcdwa.experiments.output import PAPER_TABLE_II, summary_markdown
from mcdwa.maps.formats import load_map

PLANNER_COLOURS = (("dwa", "tab:blue"), ("e-dwa", "tab:orange"), ("fuzzy-dwa", "tab:green"),
                   ("pred-dwa", "tab:purple"), ("mc-dwa", "tab:red"))
EXTRA_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
END_MARKERS = (("collision", "X"), ("stuck", "s"), ("max_steps", "^"))
OUTCOMES = (("goal", "tab:green"), ("collision", "tab:red"), ("stuck", "tab:orange"),
            ("max_steps", "gold"), ("no_path", "tab:gray"), ("error", "black"))
DISTRIBUTION_METRICS = (("MSD", "MSD (m)"), ("PL", "PL (m)"), ("PC", "PC (1/m)"),
                        ("PC_eq12", "PC_eq12 (1/m)"), ("TS", "TS (steps)"))


def require_matplotlib() -> Any:
    """Import matplotlib with the Agg backend and return ``matplotlib.pyplot``.

    Raises
    ------
    ValueError
        matplotlib is not installed (the message says how to install it).
    """
    try:
        import matplotlib
    except ImportError:
        raise ValueError("--report needs matplotlib: pip install 'mcdwa[report]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def planner_colour(name: str, planners: Sequence[str]) -> str:
    """A fixed colour for the five presets, others from a second palette by position."""
    fixed = dict(PLANNER_COLOURS)
    if name in fixed:
        return fixed[name]
    others = [p for p in planners if p not in fixed]
    return EXTRA_COLOURS[others.index(name) % len(EXTRA_COLOURS)] if name in others else "k"


def default_report_maps(rows: Sequence[dict]) -> list[str]:
    """The first map (by name) of every category, categories in order of first appearance."""
    chosen: dict[str, str] = {}
    for name in dict.fromkeys(r["map"] for r in rows):
        category = map_category(name)
        if category not in chosen or name < chosen[category]:
            chosen[category] = name
    return list(chosen.values())


def _file_safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "map"


def plot_paths(plt: Any, trajectories: Sequence[Trajectory], planners: Sequence[str],
               png: Path, *, title: str) -> Path:
    """Draw one map with the A* path and every planner's executed path (one episode each).

    Parameters
    ----------
    plt : module
        ``matplotlib.pyplot`` (from :func:`require_matplotlib`).
    trajectories : sequence of Trajectory
        Episodes of one map, pair and seed, one per planner.
    planners : sequence of str
        Legend order.
    png : Path
    title : str
    """
    first = trajectories[0]
    grid = load_map(first.map_path, **({"resolution": first.resolution}
                                       if first.resolution and first.map_path.lower().endswith(
                                           ".map") else {}))
    x0, y0, x1, y1 = grid.bounds
    figure, axes = plt.subplots(figsize=(7.0, 7.0 * grid.height / max(grid.width, 1e-9) + 0.4))
    axes.imshow(grid.blocked, origin="lower", extent=(x0, x1, y0, y1), cmap="Greys",
                vmin=0, vmax=1.4, interpolation="nearest")
    longest = max(trajectories, key=lambda t: len(t.obstacle_positions))
    for j in range(longest.obstacle_positions.shape[1]):
        track = longest.obstacle_positions[:, j]
        axes.plot(track[:, 0], track[:, 1], color="0.7", lw=1.0, zorder=1)
        axes.add_patch(plt.Circle(track[0], longest.obstacle_radii[j], color="0.6", alpha=0.6,
                                  zorder=1))
    axes.plot(first.path[:, 0], first.path[:, 1], "k--", lw=1.2, label="A* path", zorder=2)
    markers = dict(END_MARKERS)
    order = {name: i for i, name in enumerate(planners)}
    ordered = sorted(trajectories, key=lambda t: order.get(t.planner, len(order)))
    for rank, trajectory in enumerate(ordered):
        colour = planner_colour(trajectory.planner, planners)
        positions = trajectory.positions
        width = 1.2 + 2.0 * (len(ordered) - 1 - rank) / max(len(ordered) - 1, 1)  # overlaps show
        axes.plot(positions[:, 0], positions[:, 1], color=colour, lw=width, zorder=3,
                  label=f"{trajectory.planner} ({trajectory.reason})")
        if trajectory.reason in markers:
            axes.plot(*positions[-1], marker=markers[trajectory.reason], color=colour, ms=11,
                      mec="k", zorder=4)
    axes.plot(*first.start[:2], "o", color="white", mec="k", ms=9, zorder=5, label="start")
    axes.plot(*first.goal[:2], "*", color="gold", mec="k", ms=15, zorder=5, label="goal")
    axes.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x (m)", ylabel="y (m)", title=title,
             aspect="equal")
    axes.legend(loc="upper left", fontsize=8, framealpha=0.85)
    figure.tight_layout()
    figure.savefig(png, dpi=110)
    plt.close(figure)
    return png


def plot_distributions(plt: Any, rows: Sequence[dict], planners: Sequence[str],
                       png: Path) -> Path:
    """MSD / PL / PC / PC_eq12 / TS per planner: points for all simulated episodes, boxes over
    successes."""
    figure, axes = plt.subplots(1, len(DISTRIBUTION_METRICS), figsize=(4.0 * len(
        DISTRIBUTION_METRICS), 4.2))
    rng = np.random.default_rng(0)  # jitter only
    for ax, (key, label) in zip(axes, DISTRIBUTION_METRICS, strict=True):
        boxes, positions = [], []
        for i, name in enumerate(planners):
            colour = planner_colour(name, planners)
            own = [r for r in rows if r["planner"] == name and r.get(key) is not None]
            for success in (True, False):
                values = [float(r[key]) for r in own if r["success"] is success]
                if values:
                    jitter = i + rng.uniform(-0.15, 0.15, len(values))
                    ax.scatter(jitter, values, s=14, zorder=3, edgecolors=colour,
                               facecolors=colour if success else "none", linewidths=1.0)
            successes = [float(r[key]) for r in own if r["success"]]
            if successes:
                boxes.append(successes)
                positions.append(i)
        if boxes:
            ax.boxplot(boxes, positions=positions, widths=0.5, showfliers=False, zorder=2)
        ax.set_xticks(range(len(planners)), planners, rotation=30, ha="right")
        ax.set(title=label, xlim=(-0.6, len(planners) - 0.4))
        ax.grid(axis="y", alpha=0.3)
    figure.suptitle("Across maps: filled = reached the goal, hollow = did not; "
                    "boxes over successes", fontsize=10)
    figure.tight_layout()
    figure.savefig(png, dpi=110)
    plt.close(figure)
    return png


def plot_outcomes(plt: Any, rows: Sequence[dict], planners: Sequence[str], png: Path) -> Path:
    """Horizontal stacked bars: each planner's share of every episode outcome."""
    figure, axes = plt.subplots(figsize=(8.0, 0.55 * len(planners) + 1.6))
    left = np.zeros(len(planners))
    for reason, colour in OUTCOMES:
        share = np.array([
            np.mean([r["reason"] == reason for r in rows if r["planner"] == name] or [0.0])
            for name in planners])
        if share.any():
            axes.barh(range(len(planners)), share, left=left, color=colour, label=reason)
        left += share
    axes.set_yticks(range(len(planners)), planners)
    axes.invert_yaxis()
    axes.set(xlim=(0, 1), xlabel="share of episodes", title="Episode outcomes")
    axes.legend(ncol=len(OUTCOMES), fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2))
    figure.tight_layout()
    figure.savefig(png, dpi=110)
    plt.close(figure)
    return png


def write_report(out_dir: str | os.PathLike, result: BenchResult, table: dict[str, dict],
                 planners: Sequence[str], *, maps: Sequence[str] | None = None,
                 command: str | None = None, variants: dict[str, str] | None = None) -> Path:
    """Write ``report.md`` and its PNG figures to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    result : BenchResult
        Rows and trajectories (run with ``keep_trajectories=True``).
    table : dict
        :func:`mcdwa.experiments.bench.aggregate` of the rows.
    planners : sequence of str
        Order of the tables and legends.
    maps : sequence of str, optional
        Map names to draw (default :func:`default_report_maps`); the first
        pair and first seed of each.
    command : str, optional
        The command line, quoted in the report.
    variants : dict, optional
        Ablation: row label -> what it changes.

    Returns
    -------
    Path
        ``report.md``.

    Raises
    ------
    ValueError
        A map in ``maps`` that is not in the run (the message lists the run's maps).
    """
    plt = require_matplotlib()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    known = list(dict.fromkeys(r["map"] for r in result.rows))
    chosen = list(maps) if maps is not None else default_report_maps(result.rows)
    missing = [m for m in chosen if m not in known]
    if missing:
        raise ValueError(f"--report-maps: {', '.join(missing)} not in this run; maps: "
                         f"{', '.join(known)}")
    lines = ["# Benchmark report", ""]
    if any(name in PAPER_TABLE_II for name in planners):
        lines += ["Paper columns are the paper's Table II on its own maps, for reference.", ""]
    outcomes = plot_outcomes(plt, result.rows, planners, out / "outcomes.png")
    metrics = plot_distributions(plt, result.rows, planners, out / "metrics.png")
    lines += [summary_markdown(table, command=command, variants=variants), "## Outcomes", "",
              f"![outcomes]({outcomes.name})", "", "## Metric distributions across maps", "",
              f"![metrics]({metrics.name})", "", "## Paths", "",
              "Dashed: A* global path. Markers where a planner stopped: x = collision, "
              "square = stuck, triangle = step limit. Circle = start, star = goal.", ""]
    for name in chosen:
        episodes = [t for t in result.trajectories if t.map == name]
        if not episodes:
            lines += [f"- `{name}`: no simulated episode (see its rows: no path or error)", ""]
            continue
        pair, seed = min((t.pair, t.seed) for t in episodes)
        episodes = [t for t in episodes if (t.pair, t.seed) == (pair, seed)]
        png = plot_paths(plt, episodes, planners, out / f"paths_{_file_safe(name)}.png",
                         title=f"{name} (pair {pair}, seed {seed})")
        lines += [f"### {name}", "", f"![{name}]({png.name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    return report
