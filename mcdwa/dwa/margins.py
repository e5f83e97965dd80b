"""By how much one candidate satisfies or breaks each hard constraint.

The margins are the ones the decision itself was taken with
(:attr:`mcdwa.dwa.evaluate.Decision.margins`, one array per constraint from
:mod:`mcdwa.dwa.constraints`), so the playground's "why was this one rejected?"
cannot contradict the decision. A positive margin is room to spare, a negative
one the amount by which the constraint is broken.
"""

from __future__ import annotations

from typing import Any

from mcdwa.dwa.constraints import CONSTRAINTS
from mcdwa.dwa.evaluate import Decision
from mcdwa.dwa.registry import TERMS


def constraint_margins(decision: Decision, index: int) -> dict[str, dict[str, Any]]:
    """Each constraint's margin for candidate ``index`` of ``decision``.

    Parameters
    ----------
    decision : Decision
    index : int
        Candidate index in [0, K).

    Returns
    -------
    dict of constraint key -> {"satisfied": bool, "margin": float, "unit": str, "what": str}
        In the decision's attribution order; ``satisfied`` is ``margin >= 0``, the
        decision's own mask. A term that imposes a constraint (DWB's Oscillation) appears
        under its key.

    Raises
    ------
    ValueError
        ``index`` outside [0, K).
    """
    count = len(decision.controls)
    if isinstance(index, bool) or not 0 <= int(index) < count:
        raise ValueError(f"candidate index {index} is outside [0, {count})")
    index = int(index)
    out: dict[str, dict[str, Any]] = {}
    for key, margins in decision.margins.items():
        constraint = CONSTRAINTS.get(key)
        if constraint is not None:
            unit, what = constraint.unit, constraint.description
        else:
            term = TERMS.get(key)
            unit = getattr(term.function, "margin_unit", "") if term is not None else ""
            what = f"imposed by the term {key}" + (f": {term.description}" if term else "")
        margin = float(margins[index])
        out[key] = {"satisfied": bool(margin >= 0), "margin": margin, "unit": unit,
                    "what": what}
    return out
