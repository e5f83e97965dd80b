"""Benchmark aggregation: outcome rates and metric means per planner, common successes.

Rates are over the simulated episodes (reason ``goal``, ``collision``,
``stuck`` or ``max_steps``); metric means are given (a) over each planner's
successful episodes and (b) over the *common successes*: the cases (map,
pair, seed) that every planner in the run solved, so every planner is
averaged over the same episodes.

Intervals (95 %): every rate has a Wilson score interval over the simulated
episodes (:func:`wilson_interval`); every metric mean but ``planning_ms`` a
percentile bootstrap interval (:func:`bootstrap_mean_interval`, seeded, so a
rerun prints the same numbers). Success is compared pairwise against a
reference planner on the cases both simulated, with the exact McNemar test
(:func:`paired_success`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy import stats

from mcdwa.dwa.presets import PAPER_PLANNERS

SIMULATED_REASONS = ("goal", "collision", "stuck", "max_steps")
METRIC_KEYS = ("MSD", "PL", "PC", "PC_eq12", "TS", "jerk_linear", "jerk_angular", "planning_ms")
INTERVAL_KEYS = METRIC_KEYS[:-1]  # wall time gets no interval
RATES = (("success", "goal"), ("collision", "collision"), ("stuck", "stuck"),
         ("timeout", "max_steps"))  # rate name -> episode reason
CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0
DEFAULT_REFERENCE = "mc-dwa"


def wilson_interval(successes: int, trials: int, *,
                    confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """Wilson score interval of a proportion (``scipy.stats.binomtest``); None for 0 trials."""
    if trials == 0:
        return None
    interval = stats.binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=confidence, method="wilson")
    return float(interval.low), float(interval.high)


def bootstrap_mean_interval(values: Sequence[float], *, confidence: float = CONFIDENCE,
                            resamples: int = BOOTSTRAP_RESAMPLES,
                            seed: int = BOOTSTRAP_SEED) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean (``scipy.stats.bootstrap``, seeded).

    Parameters
    ----------
    values : sequence of float, length n
    confidence : float
    resamples : int
    seed : int
        Seeds the resampling, so the same values give the same interval.

    Returns
    -------
    (low, high) or None
        None for n < 2; (v, v) when every value is v.
    """
    data = np.asarray(values, dtype=float)
    if len(data) < 2:
        return None
    if np.all(data == data[0]):
        return float(data[0]), float(data[0])
    result = stats.bootstrap((data,), np.mean, confidence_level=confidence,
                             n_resamples=resamples, method="percentile",
                             rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def _values(rows: Iterable[dict], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r.get(key) is not None]


def _mean(rows: Iterable[dict], key: str) -> float | None:
    values = _values(rows, key)
    return float(np.mean(values)) if values else None


def _means(rows: list[dict]) -> dict[str, Any]:
    """Count, mean of every metric and ``ci``: metric -> bootstrap interval (or None)."""
    return {"n": len(rows), **{key: _mean(rows, key) for key in METRIC_KEYS},
            "ci": {key: bootstrap_mean_interval(_values(rows, key)) for key in INTERVAL_KEYS}}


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


def default_reference(planners: Sequence[str]) -> str | None:
    """``mc-dwa`` if it is in the run, else the first planner (None for no planner)."""
    return DEFAULT_REFERENCE if DEFAULT_REFERENCE in planners else next(iter(planners), None)


def paired_success(rows: Sequence[dict], reference: str, other: str) -> dict[str, Any]:
    """Success of ``other`` against ``reference`` over the cases both simulated.

    The cases are :func:`case_key` (map, pair, seed, overrides) where both planners
    have a simulated episode. The exact McNemar test is the two-sided binomial test of
    the discordant pairs: ``reference_only`` (b, the reference reached the goal, the
    other did not) out of b + c, with ``other_only`` = c, against p = 1/2
    (``scipy.stats.binomtest``); with no discordant pair p = 1. Over the cases both
    solved, ``difference`` is Table II of ``other`` minus that of ``reference``: the
    mean paired difference of every metric with its bootstrap interval.

    Returns
    -------
    dict
        ``reference``, ``n`` (paired cases), ``both_success``, ``reference_only``,
        ``other_only``, ``both_fail``, ``p_value``, ``difference`` ({``n``, metric ->
        mean of other - reference, ``ci``: metric -> interval}).
    """
    def simulated(name: str) -> dict[tuple, dict]:
        return {case_key(r): r for r in rows
                if r["planner"] == name and r["reason"] in SIMULATED_REASONS}

    ours, theirs = simulated(reference), simulated(other)
    cases = [case for case in ours if case in theirs]
    pairs = [(ours[case]["reason"] == "goal", theirs[case]["reason"] == "goal")
             for case in cases]
    both = [case for case, (a, b) in zip(cases, pairs, strict=True) if a and b]
    differences = {key: [float(theirs[c][key]) - float(ours[c][key]) for c in both
                         if theirs[c].get(key) is not None and ours[c].get(key) is not None]
                   for key in INTERVAL_KEYS}
    reference_only = sum(a and not b for a, b in pairs)
    other_only = sum(b and not a for a, b in pairs)
    discordant = reference_only + other_only
    return {
        "reference": reference, "n": len(pairs),
        "both_success": sum(a and b for a, b in pairs),
        "reference_only": reference_only, "other_only": other_only,
        "both_fail": sum(not a and not b for a, b in pairs),
        "p_value": (float(stats.binomtest(reference_only, discordant, 0.5).pvalue)
                    if discordant else 1.0),
        "difference": {"n": len(both), **{key: float(np.mean(v)) if v else None
                                          for key, v in differences.items()},
                       "ci": {key: bootstrap_mean_interval(v)
                              for key, v in differences.items()}},
    }


def aggregate(rows: Sequence[dict], planners: Sequence[str] | None = None, *,
              reference: str | None = None) -> dict[str, dict]:
    """Per-planner table: outcome rates and metric means, with intervals and paired tests.

    Parameters
    ----------
    rows : sequence of dict
        Episode rows (see :data:`ROW_SCHEMA`).
    planners : sequence of str, optional
        Table order (default: order of first appearance in ``rows``).
    reference : str, optional
        The planner every other one is compared with on success (default
        :func:`default_reference`).

    Returns
    -------
    dict
        planner -> {``n_episodes`` (rows), ``n_simulated`` (reason goal /
        collision / stuck / max_steps), ``n_no_path``, ``n_error``,
        ``success_rate``, ``collision_rate``, ``stuck_rate``, ``timeout_rate``
        (fractions of the simulated episodes; None without any), ``<rate>_ci``
        (their Wilson intervals), ``planning_ms`` (mean over simulated episodes),
        ``successful`` (means of :data:`METRIC_KEYS` over this planner's
        successful episodes, with their count ``n``) and
        ``common_successes`` (the same over the cases every planner solved),
        ``paper_common_successes`` (for the planners of the paper's Table II in the run,
        over the cases all of *them* solved: the paper's Table II compares those five;
        None for other planners or with fewer than two of them), each
        with ``ci`` (metric -> bootstrap interval), and ``paired``
        (:func:`paired_success` against the reference; None for the reference)}.
        A mean over no episode is None, an interval over fewer than two None.

    Raises
    ------
    ValueError
        ``reference`` is not one of the planners.
    """
    planners = list(planners) if planners is not None else list(dict.fromkeys(
        r["planner"] for r in rows))
    if reference is None:
        reference = default_reference(planners)
    elif reference not in planners:
        raise ValueError(f"--reference {reference!r} is not in the run; planners: "
                         f"{', '.join(planners)}")
    common = common_successes(rows, planners)
    paper = [name for name in planners if name in PAPER_PLANNERS]
    paper_common = common_successes(rows, paper) if len(paper) >= 2 else None
    table: dict[str, dict] = {}
    for name in planners:
        own = [r for r in rows if r["planner"] == name]
        simulated = [r for r in own if r["reason"] in SIMULATED_REASONS]

        entry: dict[str, Any] = {
            "n_episodes": len(own), "n_simulated": len(simulated),
            "n_no_path": sum(r["reason"] == "no_path" for r in own),
            "n_error": sum(r["reason"] == "error" for r in own)}
        for rate, reason in RATES:
            count = sum(r["reason"] == reason for r in simulated)
            entry[f"{rate}_rate"] = count / len(simulated) if simulated else None
            entry[f"{rate}_ci"] = wilson_interval(count, len(simulated))
        table[name] = {
            **entry,
            "planning_ms": _mean(simulated, "planning_ms"),
            "recoveries": _mean(simulated, "recoveries"),  # per simulated episode
            "recovery_time": _mean(simulated, "recovery_time"),  # s per simulated episode
            "replans": _mean(simulated, "replans"),
            "successful": _means([r for r in own if r["reason"] == "goal"]),
            "common_successes": _means([r for r in own if r["reason"] == "goal"
                                        and case_key(r) in common]),
            "paper_common_successes": None if paper_common is None or name not in paper
            else _means([r for r in own if r["reason"] == "goal"
                         and case_key(r) in paper_common]),
            "paired": None if name == reference else paired_success(rows, reference, name),
        }
    return table
