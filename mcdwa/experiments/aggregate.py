"""Benchmark aggregation: outcome rates and metric means per planner, common successes.

Rates are over the simulated episodes (reason ``goal``, ``collision``,
``stuck`` or ``max_steps``); metric means are given (a) over each planner's
successful episodes and (b) over the *common successes*: the cases (map,
pair, seed) that every planner in the run solved, so every planner is
averaged over the same episodes.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

SIMULATED_REASONS = ("goal", "collision", "stuck", "max_steps")
METRIC_KEYS = ("MSD", "PL", "PC", "TS", "jerk_linear", "jerk_angular", "planning_ms")


def _mean(rows: Iterable[dict], key: str) -> float | None:
    values = [float(r[key]) for r in rows if r.get(key) is not None]
    return float(np.mean(values)) if values else None


def _means(rows: list[dict]) -> dict[str, Any]:
    return {"n": len(rows), **{key: _mean(rows, key) for key in METRIC_KEYS}}


def case_key(row: dict) -> tuple:
    """What makes episodes of different planners comparable: map, pair, seed, overrides."""
    return (row["map_path"], row["pair"], row["seed"],
            json.dumps(row.get("overrides") or {}, sort_keys=True))


def common_successes(rows: Sequence[dict], planners: Sequence[str] | None = None) -> set[tuple]:
    """The cases (see :func:`case_key`) that every planner solved (reason ``goal``)."""
    planners = list(planners) if planners is not None else list(dict.fromkeys(
        r["planner"] for r in rows))
    solved: dict[tuple, set[str]] = {}
    for row in rows:
        if row["reason"] == "goal":
            solved.setdefault(case_key(row), set()).add(row["planner"])
    return {case for case, who in solved.items() if set(planners) <= who}


def aggregate(rows: Sequence[dict], planners: Sequence[str] | None = None) -> dict[str, dict]:
    """Per-planner table: outcome rates and metric means.

    Parameters
    ----------
    rows : sequence of dict
        Episode rows (see :data:`ROW_SCHEMA`).
    planners : sequence of str, optional
        Table order (default: order of first appearance in ``rows``).

    Returns
    -------
    dict
        planner -> {``n_episodes`` (rows), ``n_simulated`` (reason goal /
        collision / stuck / max_steps), ``n_no_path``, ``n_error``,
        ``success_rate``, ``collision_rate``, ``stuck_rate``, ``timeout_rate``
        (fractions of the simulated episodes; None without any),
        ``planning_ms`` (mean over simulated episodes),
        ``successful`` (means of :data:`METRIC_KEYS` over this planner's
        successful episodes, with their count ``n``) and
        ``common_successes`` (the same over the cases every planner solved)}.
        A mean over no episode is None.
    """
    planners = list(planners) if planners is not None else list(dict.fromkeys(
        r["planner"] for r in rows))
    common = common_successes(rows, planners)
    table: dict[str, dict] = {}
    for name in planners:
        own = [r for r in rows if r["planner"] == name]
        simulated = [r for r in own if r["reason"] in SIMULATED_REASONS]

        def rate(reason: str, simulated: list[dict] = simulated) -> float | None:
            if not simulated:
                return None
            return sum(r["reason"] == reason for r in simulated) / len(simulated)

        table[name] = {
            "n_episodes": len(own), "n_simulated": len(simulated),
            "n_no_path": sum(r["reason"] == "no_path" for r in own),
            "n_error": sum(r["reason"] == "error" for r in own),
            "success_rate": rate("goal"), "collision_rate": rate("collision"),
            "stuck_rate": rate("stuck"), "timeout_rate": rate("max_steps"),
            "planning_ms": _mean(simulated, "planning_ms"),
            "successful": _means([r for r in own if r["reason"] == "goal"]),
            "common_successes": _means([r for r in own if r["reason"] == "goal"
                                        and case_key(r) in common]),
        }
    return table
