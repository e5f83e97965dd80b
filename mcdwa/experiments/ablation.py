"""Ablation: a planner and one variant per component, each removed or made classic.

Components are found in the planner's own term list and parameters, so any
preset that has them can be ablated (``mcdwa bench --ablate my-preset.yaml``):

- ``classic-heading``: a dual heading term (``dual_heading`` > 0) replaced by
  Fox's ``heading`` at the same weight (aimed at the same goal point);
- ``gatt-straight``: G_att measured along the path (``goal_source=path_progress``)
  replaced by the straight-line distance to the path carrot
  (``goal_source=path_lookahead``; the heading terms aim at the same carrot in
  both, so only G_att changes);
- ``gatt-final``: ``goal_source=final``, the paper's literal reading: G_att's
  straight-line distance to the final goal, *and* the heading terms aim at the
  final goal (one setting governs both, so this row changes two things);
- ``no-gatt``: ``goal_attraction`` weight 0;
- ``no-path-adherence``, ``no-curvature``: that term's weight 0;
- ``no-jerk``: both jerk terms' weights 0;
- ``no-lateral-limit``: ``use_lateral_limit=False``;
- ``constant-rollouts``: ``rollout_model=constant`` instead of ``ramp``.

A term at weight 0 is still evaluated but adds nothing to any total, so the
choice is that of the planner without it.
"""

from __future__ import annotations

from typing import Any

from mcdwa.dwa.planners import make_planner
from mcdwa.experiments.bench import PlannerVariant

JERK_TERMS = ("jerk_linear", "jerk_angular")
COMPONENTS = ("dual_heading", "goal_attraction", "path_adherence", "curvature_variation",
              "jerk_linear / jerk_angular (weight > 0)", "use_lateral_limit=true",
              "rollout_model=ramp")


def ablation_variants(planner: str, overrides: dict[str, Any] | None = None
                      ) -> list[PlannerVariant]:
    """The one-component-at-a-time variants of ``planner`` (see the module docstring).

    Parameters
    ----------
    planner : str
        Preset name or preset file (the base row keeps this label).
    overrides : dict, optional
        The run's ``--set`` overrides (components are judged on the planner as configured).

    Returns
    -------
    list of PlannerVariant
        Labelled ``<preset name>-<suffix>``, in the order of the module docstring.

    Raises
    ------
    ValueError
        The planner has none of the components (the message lists them).
    """
    built = make_planner(planner, **(overrides or {}))
    weights, params = built.weights, built.params
    variants: list[PlannerVariant] = []

    def add(suffix: str, description: str, **changes: Any) -> None:
        variants.append(PlannerVariant(f"{built.name}-{suffix}", planner,
                                       tuple(changes.items()), description))

    if weights.get("dual_heading", 0.0) > 0:
        add("classic-heading", "dual heading -> Fox heading at the same weight, aimed where "
            "it aimed", dual_heading=0.0,
            heading=weights.get("heading", 0.0) + weights["dual_heading"],
            **{"heading.goal_source": built.options("dual_heading")["goal_source"]})
    if weights.get("goal_attraction", 0.0) > 0:
        goal_source = built.options("goal_attraction")["goal_source"]
        if goal_source == "path_progress":
            add("gatt-straight", "G_att along the path -> straight line to the path carrot "
                "(goal_source=path_lookahead)", goal_source="path_lookahead")
        if goal_source != "final":
            add("gatt-final", "G_att straight to the final goal, heading terms aimed at the "
                "final goal too (goal_source=final)", goal_source="final")
        add("no-gatt", "G_att off", goal_attraction=0.0)
    for term, suffix, description in (("path_adherence", "no-path-adherence",
                                       "path adherence off"),
                                      ("curvature_variation", "no-curvature", "curvature off")):
        if weights.get(term, 0.0) > 0:
            add(suffix, description, **{term: 0.0})
    jerks = {term: 0.0 for term in JERK_TERMS if weights.get(term, 0.0) > 0}
    if jerks:
        add("no-jerk", "jerk off (" + ", ".join(jerks) + ")", **jerks)
    if params.use_lateral_limit:
        add("no-lateral-limit", "lateral acceleration limit off", use_lateral_limit=False)
    if params.rollout_model == "ramp":
        add("constant-rollouts", "ramp rollouts -> constant", rollout_model="constant")
    if not variants:
        raise ValueError(f"--ablate {planner!r}: the planner has nothing to ablate; it needs "
                         f"one of {', '.join(COMPONENTS)}")
    return variants
