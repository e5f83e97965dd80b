"""How far each weight of a frozen cycle can move before the choice changes, exactly.

For a fixed normalisation the total is linear in every weight:
``total_k(w_j + Δ) = total_k + Δ · n_jk`` with ``n_jk`` term j's normalised value
of candidate k. The chosen candidate b is overtaken by an admissible k when
``total_k + Δ n_jk`` passes ``total_b + Δ n_jb``, i.e. at

    Δ_k = (total_b - total_k) / (n_jk - n_jb)

for Δ of the sign of the denominator. The smallest such |Δ| over k, in either
direction, is where the choice first changes, and that k is the new choice. When
several candidates cross at the same Δ, the one with the steepest slope leads just
past it (then the lowest index, as in :func:`mcdwa.dwa.evaluate.choose`).
Everything is one (J, K) array operation.

An MPPI cycle (``objective == "cost"``) has costs, lower is better, and a critic's
cost ``(w_j r_jk) ** p_j`` is linear in ``x_j = w_j ** p_j`` (``r_jk`` its raw
term, p_j its integer cost_power, w_j >= 0): ``cost_k(x_j + Δx) = cost_k + Δx ·
r_jk ** p_j``. The same crossing, with the score -cost and slope
``r_jb ** p - r_jk ** p``, gives Δx; the weight is then ``(x_j + Δx) ** (1/p)``.
The "choice" is the cheapest sample (the largest softmax weight): what the playground
marks, not the command (a weighted mean, which moves with every weight).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcdwa.dwa.evaluate import Decision
from mcdwa.dwa.params import WEIGHT_RANGE


def weight_sensitivity(decision: Decision, *,
                       weight_range: tuple[float, float] = WEIGHT_RANGE) -> dict[str, Any]:
    """The smallest change of each weight alone that changes the chosen candidate.

    Parameters
    ----------
    decision : Decision
        The frozen cycle.
    weight_range : (float, float)
        A change that would take a weight outside this range is not reported.

    Returns
    -------
    dict of term key -> {"weight": float, "increase": entry or None, "decrease": entry or None}
        (an MPPI cycle: the cheapest sample, see the module docstring)
        An entry is ``{"delta": Δ, "weight": w + Δ, "candidate": k}``: at weight w + Δ
        candidate k ties with the chosen one and takes over just past it (at it, when
        k has the lower index). None when no admissible candidate overtakes within
        ``weight_range``. Empty dict when the cycle has no choice (no admissible
        candidate) or only one admissible candidate.
    """
    best = decision.best
    keys = decision.term_keys
    if best < 0 or decision.admissible.sum() < 2 or not keys:
        return {}
    weights = np.array([decision.weights[key] for key in keys])  # (J,)
    if getattr(decision, "objective", "") == "cost":  # MPPI: linear in x = w ** p
        powers = np.array([float(decision.powers.get(key, 1)) for key in keys])  # (J,)
        coefficient = np.stack([decision.raw[key] ** powers[j]
                                for j, key in enumerate(keys)])  # (J, K)
        gap = decision.total - decision.total[best]  # (K,), >= 0: best is the cheapest
        slope = coefficient[:, best:best + 1] - coefficient  # (J, K), of the score -cost
        position = weights ** powers  # (J,), x
        low, high = (float(bound) ** powers for bound in weight_range)
    else:
        normalised = np.stack([decision.normalised[key] for key in keys])  # (J, K)
        gap = decision.total[best] - decision.total  # (K,), >= 0 over the admissible
        slope = normalised - normalised[:, best:best + 1]  # (J, K)
        position, powers = weights, None
        low, high = weight_range
    others = decision.admissible.copy()
    others[best] = False
    out: dict[str, Any] = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = np.maximum(gap, 0.0)[None, :] / slope  # (J, K), signed Δ
    for sign, name, limit in ((1.0, "increase", high - position), (-1.0, "decrease",
                                                                    position - low)):
        valid = others[None, :] & (sign * slope > 0) & np.isfinite(crossing)
        distance = np.where(valid, np.abs(crossing), np.inf)  # (J, K), |Δ|
        reach = distance.min(axis=1)  # (J,)
        tied = distance <= reach[:, None] * (1.0 + 1e-12) + 1e-15
        first = np.argmax(np.where(tied, sign * slope, -np.inf), axis=1)  # steepest, lowest k
        for j, key in enumerate(keys):
            out.setdefault(key, {"weight": float(weights[j])})
            if np.isfinite(reach[j]) and reach[j] <= limit[j] + 1e-12:
                delta = sign * float(reach[j])
                if powers is not None:  # back from x to the weight
                    moved = max(float(position[j]) + delta, 0.0) ** (1.0 / float(powers[j]))
                    delta = float(moved) - float(weights[j])
                out[key][name] = {"delta": delta, "weight": float(weights[j]) + delta,
                                  "candidate": int(first[j])}
            else:
                out[key][name] = None
    return out
