"""``GET /planners``: presets, their defaults, every parameter's range and unit, the terms."""

from __future__ import annotations

from fastapi import APIRouter

from mcdwa.dwa.params import WEIGHT_RANGE, parameter_specs
from mcdwa.dwa.planners import PLANNER_NAMES, make_planner
from mcdwa.dwa.terms import TERMS

from ..models import PlannerList

router = APIRouter(tags=["planners"])


def _planner_list() -> PlannerList:
    planners = []
    for name in PLANNER_NAMES:
        planner = make_planner(name)
        defaults = planner.params.to_dict()
        planners.append({"name": name, "description": planner.description,
                         "weights": defaults.pop("weights"), "defaults": defaults})
    specs = {key: {**spec, "choices": list(spec["choices"]) if "choices" in spec else None}
             for key, spec in parameter_specs().items()}
    terms = {key: {"unit": spec.unit, "equation": spec.equation,
                   "description": spec.description} for key, spec in TERMS.items()}
    return PlannerList(planners=planners, parameters=specs, terms=terms,
                       weight_range=list(WEIGHT_RANGE))


_CACHED = _planner_list()


@router.get("/planners", response_model=PlannerList,
            summary="Planner presets, parameter ranges and units, score terms")
def list_planners() -> PlannerList:
    """Names, descriptions, default parameters and weights of every preset; each
    parameter's kind, default, range, unit, group and help; each score term's unit and
    source equation. Any parameter name or term key can be sent in a request's `params`."""
    return _CACHED
