"""Re-score a frozen planning cycle with other weights: same rollouts, same context.

A :class:`~mcdwa.dwa.evaluate.Decision` keeps every term's normalised value per
candidate, and the normalisation of a term never depends on the weights, so a
new weight vector changes only ``weighted = w * normalised``, the total and the
choice. Nothing is rolled out or evaluated again: this is what lets the
playground ask "what if this weight were 3?" on a past cycle in well under a
millisecond per thousand candidates.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from mcdwa.dwa.evaluate import Decision, choose
from mcdwa.dwa.params import ParameterError, check_weight


def check_rescore_weights(decision: Decision, weights: Mapping[str, float]) -> dict[str, float]:
    """The decision's weights with ``weights`` applied, every value checked.

    Raises
    ------
    ParameterError
        A key the decision did not evaluate (its normalised values are unknown),
        or a weight outside :data:`mcdwa.dwa.params.WEIGHT_RANGE`.
    """
    unknown = [key for key in weights if key not in decision.normalised]
    if unknown:
        raise ParameterError(f"cannot re-score weight(s) {', '.join(map(repr, unknown))}: the "
                             f"frozen cycle evaluated only {', '.join(decision.term_keys)}")
    merged = dict(decision.weights)
    merged.update({key: check_weight(key, value) for key, value in weights.items()})
    return merged


def rescore(decision: Decision, weights: Mapping[str, float]) -> Decision:
    """The same cycle scored with other weights.

    Parameters
    ----------
    decision : Decision
        The frozen cycle (K candidates).
    weights : mapping of term key -> float
        New weights of some or all of the decision's terms; the others keep theirs.

    Returns
    -------
    Decision
        A copy sharing ``controls``, ``rollouts``, ``raw``, ``normalised``,
        ``constraints`` and ``window`` with ``decision``, with new ``weights``,
        ``weighted``, ``total`` (K,), ``best``, ``runner_up`` and ``command``
        (the new best candidate's first-period velocity). A cycle without an
        admissible candidate keeps its fallback command, which no weight changes.

    Raises
    ------
    ParameterError
        See :func:`check_rescore_weights`.

    Notes
    -----
    An MPPI cycle (``objective == "cost"``) is re-weighted by
    :meth:`mcdwa.mppi.planner.MPPIDecision.rescore`: the same samples' costs
    ``Σ (w · raw) ** power`` plus their control cost, the softmax weights and the
    optimizer's update from them; ``best`` is then the cheapest sample.
    """
    merged = check_rescore_weights(decision, weights)
    if getattr(decision, "objective", "") == "cost":  # an MPPI cycle: its own update
        return decision.rescore(merged)
    weighted = {key: merged[key] * decision.normalised[key] for key in decision.normalised}
    total = (np.sum(list(weighted.values()), axis=0) if weighted
             else np.zeros(len(decision.controls)))
    best, runner_up = choose(total, decision.admissible)
    command = decision.rollouts[best, 1, 3:5].astype(float) if best >= 0 else decision.command
    return dataclasses.replace(decision, weights=merged, weighted=weighted, total=total,
                               best=best, runner_up=runner_up, command=command)
