"""``POST /plan``, ``POST /step``, ``POST /simulate`` (plain ``def``: run in the threadpool)."""

from __future__ import annotations

import functools
from typing import Annotated

from fastapi import APIRouter, Request

from ..body import Parsed, json_body, request_body
from ..errors import BODY_ERRORS
from ..models import (
    PlanRequest,
    PlanResponse,
    SimulateRequest,
    SimulateResponse,
    StepRequest,
    StepResponse,
)
from ..service import run_plan, run_simulate, run_step

router = APIRouter(tags=["planning"])

_ERRORS = {**BODY_ERRORS, 503: {"description": "the work took longer than its time limit "
                                                "(`plan_time_limit_s`, `simulate_time_limit_s`)"}}


def bounded(request: Request, kind: str, fn, body):
    """``fn(maps, body)`` in the app's work pool within its time limit (503 beyond)."""
    state = request.app.state
    return state.work.run(state.time_limits[kind], f"{kind}_time_limit_s", fn, state.maps, body)


def with_robot(request: Request, fn):
    """``fn`` with the app's default robot (``mcdwa api --robot``) for bodies naming none."""
    return functools.partial(fn, default_robot=request.app.state.default_robot)


@router.post("/plan", response_model=PlanResponse, responses=_ERRORS,
             openapi_extra=request_body(PlanRequest),
             summary="Global path (A* / Dijkstra on the inflated grid, smoothed)")
def plan(request: Request, body: Annotated[Parsed, json_body(PlanRequest)]) -> dict:
    """The path the simulator and the viewer would plan: optimal 8-connected grid path on
    the map inflated by `robot_radius + safety_margin`, line-of-sight shortcut, resampled.
    422 with the reason when there is none (endpoint outside the map, in an obstacle, in
    the inflated zone, or not connected)."""
    return bounded(request, "plan", run_plan, body)


@router.post("/step", response_model=StepResponse, response_model_exclude_none=False,
             responses=_ERRORS, openapi_extra=request_body(StepRequest),
             summary="One planning cycle: the command and why")
def step(request: Request, body: Annotated[Parsed, json_body(StepRequest)]) -> dict:
    """Exactly `mcdwa.make_planner(planner, **params).step(state, grid, path, goal,
    obstacles=obstacles, history=history).to_dict(...)`. With `include_candidates`,
    every candidate's control, total, admissibility, rejecting constraint and each term's
    raw / normalised / weighted value (and rollouts with `include_rollouts`)."""
    return bounded(request, "plan", with_robot(request, run_step), body)


@router.post("/simulate", response_model=SimulateResponse, responses=_ERRORS,
             openapi_extra=request_body(SimulateRequest),
             summary="A whole episode: trajectory, commands, metrics")
def simulate(request: Request,
             body: Annotated[Parsed, json_body(SimulateRequest)]) -> dict:
    """`mcdwa.simulate` on the map with the map's moving obstacles (seeded phases);
    ends on goal, collision, stuck or max_steps."""
    return bounded(request, "simulate", with_robot(request, run_simulate), body)
