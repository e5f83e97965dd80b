"""``POST /plan``, ``POST /step``, ``POST /simulate``: their work in the work pool (time
limits), path searches in the path process, planning cycles on the cycle thread."""

from __future__ import annotations

from functools import partial
from typing import Annotated

import anyio
from fastapi import APIRouter, Depends, Request

from ..body import Parsed, json_body, request_body
from ..budget import path_process_ready
from ..errors import BODY_ERRORS
from ..models import (
    PlanRequest,
    PlanResponse,
    SimulateRequest,
    SimulateResponse,
    StepRequest,
    StepResponse,
)
from ..service import prepare_step, run_plan, run_simulate, step_cycle

router = APIRouter(tags=["planning"])
# the path process's first start is awaited before a route's time limit begins
_PATHS_READY = [Depends(path_process_ready)]

_ERRORS = {**BODY_ERRORS, 503: {"description": "the work took longer than its time limit "
                                                "(`plan_time_limit_s`, `simulate_time_limit_s`)"}}


def bounded(request: Request, kind: str, fn, body):
    """``fn(maps, body)`` in the app's work pool within its time limit (503 beyond)."""
    state = request.app.state
    return state.work.run(state.time_limits[kind], f"{kind}_time_limit_s", fn, state.maps, body)


@router.post("/plan", response_model=PlanResponse, responses=_ERRORS, dependencies=_PATHS_READY,
             openapi_extra=request_body(PlanRequest),
             summary="Global path (A* / Dijkstra on the inflated grid, smoothed)")
def plan(request: Request, body: Annotated[Parsed, json_body(PlanRequest)]) -> dict:
    """The path the simulator and the viewer would plan: optimal 8-connected grid path on
    the map inflated by `robot_radius + safety_margin`, line-of-sight shortcut, resampled.
    422 with the reason when there is none (endpoint outside the map, in an obstacle, in
    the inflated zone, or not connected)."""
    return bounded(request, "plan", partial(run_plan, paths=request.app.state.paths), body)


@router.post("/step", response_model=StepResponse, response_model_exclude_none=False,
             dependencies=_PATHS_READY,
             responses=_ERRORS, openapi_extra=request_body(StepRequest),
             summary="One planning cycle: the command and why")
async def step(request: Request, body: Annotated[Parsed, json_body(StepRequest)]) -> dict:
    """Exactly `mcdwa.make_planner(planner, **params).step(state, grid, path, goal,
    obstacles=obstacles, history=history).to_dict(...)`. With `include_candidates`,
    every candidate's control, total, admissibility, rejecting constraint and each term's
    raw / normalised / weighted value (and rollouts with `include_rollouts`)."""
    # The map, the checks and the path (A* in the path process) within the time limit in
    # the work pool; the cycle on the app's cycle thread (`step_threads`), as a session
    # step's: cycles of concurrent clients in more threads only contend for the GIL.
    state = request.app.state
    prepared = await anyio.to_thread.run_sync(
        bounded, request, "plan", partial(prepare_step, paths=state.paths,
                                           default_robot=state.default_robot), body)
    return await anyio.to_thread.run_sync(step_cycle, prepared, limiter=state.step_limiter)


@router.post("/simulate", response_model=SimulateResponse, responses=_ERRORS,
             openapi_extra=request_body(SimulateRequest),
             summary="A whole episode: trajectory, commands, metrics")
def simulate(request: Request,
             body: Annotated[Parsed, json_body(SimulateRequest)]) -> dict:
    """`mcdwa.simulate` on the map with the map's moving obstacles (seeded phases);
    ends on goal, collision, stuck or max_steps."""
    return bounded(request, "simulate",
                   partial(run_simulate, default_robot=request.app.state.default_robot), body)
