"""``/sessions``: controller sessions (create, step, new goal, state, end)."""

from __future__ import annotations

from functools import partial
from typing import Annotated

import anyio
from fastapi import APIRouter, Depends, Path, Request, Response

from ..body import Parsed, json_body, request_body
from ..budget import path_process_ready
from ..errors import BODY_ERRORS
from ..models import (
    SessionCreate,
    SessionGoal,
    SessionInfo,
    SessionStepRequest,
    SessionStepResponse,
)
from ..service import (
    REPLAN,
    create_session,
    session_cycle,
    session_goal,
    session_path,
    session_replan,
    session_step,
)

# the path process's first start is awaited before a route's time limit begins
router = APIRouter(prefix="/sessions", tags=["sessions"],
                   dependencies=[Depends(path_process_ready)])

SessionId = Annotated[str, Path(min_length=1, max_length=100, description="from POST /sessions")]
_ERRORS = {**BODY_ERRORS, 503: {"description": "too many sessions, or too much session memory, "
                                               "or the work took longer than "
                                               "`plan_time_limit_s`"}}
_STEP_ERRORS = {**_ERRORS, 409: {"description": "the session changed while this request ran "
                                                "(another step or goal of it at the same "
                                                "time, on another connection)"}}
_CREATE_ERRORS = {**_ERRORS, 429: {"description": "this client address holds its quota of "
                                                  "sessions (`sessions_per_client`)"}}


def _bounded(request: Request, fn, *args):
    state = request.app.state
    return state.work.run(state.time_limits["plan"], "plan_time_limit_s", fn, *args)


_ID = {"session_id": "$response.body#/id"}
# What a client does next with a new session (OpenAPI links; schemathesis's stateful phase
# follows them): step from the path's first point, which is the checked start.
_LINKS = {
    "step": {"operationId": "session_step", "parameters": _ID,
             "requestBody": {"state": ["$response.body#/path/0/0", "$response.body#/path/0/1",
                                       0.0, 0.0, 0.0]}},
    "goal": {"operationId": "session_goal", "parameters": _ID,
             "requestBody": {"goal": "$response.body#/goal"}},
    "get": {"operationId": "session_info", "parameters": _ID},
    "end": {"operationId": "session_end", "parameters": _ID},
}


@router.post("", response_model=SessionInfo, status_code=201,
             responses={**_CREATE_ERRORS, 201: {"description": "the session", "links": _LINKS}},
             openapi_extra=request_body(SessionCreate),
             summary="Start a session: plan the global path once")
def start(request: Request, body: Annotated[Parsed, json_body(SessionCreate)]) -> dict:
    """Answers with the session id and the planned path (polyline vertices). The server
    keeps the path, the command history and the obstacle tracks."""
    state = request.app.state
    client = request.client.host if request.client is not None else ""
    return _bounded(request, partial(create_session, client=client, paths=state.paths,
                                     default_robot=state.default_robot,
                                     scenarios=getattr(state, "scenario_codes", None)),
                    state.maps, state.sessions, body)


@router.post("/{session_id}/step", response_model=SessionStepResponse, operation_id="session_step",
             responses=_STEP_ERRORS, openapi_extra=request_body(SessionStepRequest),
             summary="One planning cycle of a session")
async def step(request: Request, session_id: SessionId,
               parsed: Annotated[Parsed, json_body(SessionStepRequest)]) -> dict:
    """The Decision for `state`, against the session's path, history and obstacles; the
    path is re-planned from the state only when the state is farther than `corridor` from
    it (`replanned`)."""
    # The cycle runs in a worker thread, as a plain `def` route's would, but on the
    # app's own limiter (`step_threads`, default 1): concurrent CPU-bound cycles in more
    # threads only contend for the GIL. A re-plan never holds that thread: the cycle
    # answers REPLAN, the path is planned in the path process (its time limit) from
    # another thread, and the cycle then runs with it. One step of a session at a time.
    state = request.app.state
    body, sessions = parsed.body, state.sessions
    if sessions.shared:
        return await _shared_step(state, session_id, body)
    sessions.get(session_id, touch=False)  # 404 before anything else
    async with sessions.step_lock(session_id):
        out = await anyio.to_thread.run_sync(
            partial(session_step, sessions, session_id, body, replan_later=True),
            limiter=state.step_limiter)
        if out is REPLAN:
            planned = await anyio.to_thread.run_sync(
                partial(session_replan, sessions, session_id, body, paths=state.paths))
            out = await anyio.to_thread.run_sync(
                partial(session_step, sessions, session_id, body, planned=planned),
                limiter=state.step_limiter)
    return out


async def _shared_step(state, session_id: str, body: SessionStepRequest) -> dict:
    """A step of a shared store's session in one hop to the cycle thread: its read, the
    cycle and its write (:func:`_shared_cycle`). A re-plan never holds that thread: the
    read session comes back with :data:`REPLAN`, its path is planned in the default pool
    (the path process), then a second hop runs the cycle with it and writes. The session
    read is this step's own object until its commit."""
    sessions = state.sessions
    async with sessions.step_lock(session_id):
        out = await anyio.to_thread.run_sync(
            partial(_shared_cycle, sessions, session_id, body), limiter=state.step_limiter)
        if isinstance(out, tuple):  # (REPLAN, session): off the corridor
            session = out[1]
            planned = await anyio.to_thread.run_sync(
                partial(session_path, session, body, paths=state.paths))
            out = await anyio.to_thread.run_sync(
                partial(_shared_cycle, sessions, session_id, body, session=session,
                        planned=planned), limiter=state.step_limiter)
    return out


def _shared_cycle(sessions, session_id: str, body: SessionStepRequest, *, session=None,
                  planned=None) -> dict | tuple:
    """Read (unless ``session`` is given), cycle and commit a shared session's step in
    this one thread: one hop from the event loop instead of three (each hop is a thread
    wake-up and a loop wake-up, about 0.1 ms of CPU together, measured). Without
    ``planned``, an off-corridor state returns ``(REPLAN, session)`` and writes nothing."""
    if session is None:
        session = sessions.get(session_id)
    out = session_cycle(sessions, session, body, planned=planned, replan_later=planned is None,
                        commit=False)
    if out is REPLAN:
        return REPLAN, session
    sessions.commit(session, path_changed=out["replanned"])
    return out


@router.post("/{session_id}/goal", response_model=SessionInfo, operation_id="session_goal",
             responses=_STEP_ERRORS, openapi_extra=request_body(SessionGoal),
             summary="A new goal: re-plan from the last reported position")
def goal(request: Request, session_id: SessionId,
         parsed: Annotated[Parsed, json_body(SessionGoal)]) -> dict:
    state = request.app.state
    return _bounded(request, partial(session_goal, paths=state.paths), state.sessions,
                    session_id, parsed.body)


@router.get("/{session_id}", response_model=SessionInfo, operation_id="session_info",
            responses={404: BODY_ERRORS[404], 503: {"description": "the shared store cannot be "
                                                              "reached"}},
            summary="A session's path, history, obstacle tracks and metrics")
def get(request: Request, session_id: SessionId) -> dict:
    return request.app.state.sessions.get(session_id, touch=False).info()


@router.delete("/{session_id}", status_code=204, operation_id="session_end",
               responses={404: BODY_ERRORS[404], 503: {"description": "the shared store cannot "
                                                                 "be reached"}},
               summary="End a session")
def end(request: Request, session_id: SessionId) -> Response:
    request.app.state.sessions.delete(session_id)
    return Response(status_code=204)

