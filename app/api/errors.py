"""One error format for every 4xx and 5xx: RFC 9457 problem details.

``application/problem+json``::

    {"type": "urn:mcdwa:problem:parameter_error", "title": "Unprocessable Content",
     "status": 422, "detail": "body.params.v_max: v_max = 9.0 m/s is outside [0.0, 5.0]",
     "errors": [{"loc": ["body", "params", "v_max"], "msg": "...", "type": "parameter_error"}]}

``errors`` lists every problem; ``loc`` names the offending field
(``["body", "params", "v_max"]``). Core exceptions are mapped to 4xx here, so a bad
value the core rejects never becomes a 500: :class:`~mcdwa.ParameterError`,
:class:`~mcdwa.MapError`, :class:`~mcdwa.NoPathError`, a start, state or goal off
the map or in an obstacle (``StartGoalError``) and any other ``ValueError``
give 422. Anything else is a 500 whose body names no file, line or value.
"""

from __future__ import annotations

from collections.abc import Sequence
from http import HTTPStatus

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from mcdwa.astar import NoPathError
from mcdwa.checks import StartGoalError
from mcdwa.dwa.params import ParameterError
from mcdwa.maps.grid import MapError

from .state import UnknownMapError
from .store import StoreUnavailable

PROBLEM_JSON = "application/problem+json"


def problem(status: int, errors: Sequence[dict], kind: str | None = None) -> dict:
    """An RFC 9457 body: type, title, status, detail (the errors joined), errors."""
    kind = kind or (errors[0]["type"] if errors else "error")
    detail = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" if e["loc"] else e["msg"]
                       for e in errors)
    try:
        title = HTTPStatus(status).phrase
    except ValueError:
        title = "Error"
    return {"type": f"urn:mcdwa:problem:{kind}", "title": title, "status": status,
            "detail": detail, "errors": list(errors)}


ERROR_EXAMPLE = problem(422, [{"loc": ["body", "params", "v_max"],
                               "msg": "v_max = 9.0 m/s is outside [0.0, 5.0]",
                               "type": "parameter_error"}])


def _example(status: int, loc: list, msg: str, kind: str) -> dict:
    return {PROBLEM_JSON: {"schema": {"$ref": "#/components/schemas/Problem"},
                           "example": problem(status, [{"loc": loc, "msg": msg,
                                                        "type": kind}])}}


BODY_ERRORS: dict[int | str, dict] = {
    400: {"description": "the body is not UTF-8 text, or a bad Content-Length header",
          "content": _example(400, ["body"], "malformed request body: not UTF-8 encoded JSON",
                              "body_invalid")},
    404: {"description": "unknown map id or planner name",
          "content": _example(404, ["body", "map_id"], "unknown map id 'x'; known: ...",
                              "not_found")},
    413: {"description": "request body larger than the limit (see `GET /limits`)",
          "content": _example(413, ["body"], "request body exceeds the limit of 20971520 bytes",
                              "body_too_large")},
    422: {"description": "invalid input, no path, or a limit exceeded: the message names the "
                         "field and the allowed range",
          "content": {PROBLEM_JSON: {"schema": {"$ref": "#/components/schemas/Problem"},
                                     "example": ERROR_EXAMPLE}}},
    415: {"description": "the body is not `application/json` (nor, for `POST /maps`, "
                         "`multipart/form-data`)",
          "content": _example(415, ["header", "content-type"], "content-type text/plain is "
                              "not accepted; send application/json", "unsupported_media_type")},
}


class ApiError(Exception):
    """A 4xx with a field location.

    Parameters
    ----------
    status : int
        HTTP status code.
    loc : sequence of str or int
        Where the problem is, e.g. ``("body", "goal")``.
    msg : str
        What is wrong and what is allowed.
    kind : str
        Machine-readable error type (``"not_found"``, ``"limit_exceeded"``, ...).
    """

    def __init__(self, status: int, loc: Sequence[str | int], msg: str, kind: str, *,
                 headers: dict[str, str] | None = None) -> None:
        super().__init__(msg)
        self.status, self.loc, self.msg, self.kind = status, list(loc), msg, kind
        self.headers = headers or {}


def error_body(status: int, loc: Sequence[str | int], msg: str, kind: str) -> dict:
    return problem(status, [{"loc": list(loc), "msg": msg, "type": kind}])


def _response(status: int, loc: Sequence[str | int], msg: str, kind: str) -> JSONResponse:
    return JSONResponse(error_body(status, loc, msg, kind), status_code=status,
                        media_type=PROBLEM_JSON)


def _plain_loc(loc: Sequence) -> list[str | int]:
    return [part if isinstance(part, int | str) else str(part) for part in loc]


async def _api_error(request: Request, exc: ApiError) -> JSONResponse:
    response = _response(exc.status, exc.loc, exc.msg, exc.kind)
    response.headers.update(exc.headers)
    return response


async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    # The offending input is not echoed: it can be a multi-megabyte array.
    detail = [{"loc": _plain_loc(error.get("loc", ())), "msg": str(error.get("msg", "")),
               "type": str(error.get("type", "value_error"))} for error in exc.errors()]
    for item, error in zip(detail, exc.errors(), strict=True):
        if error.get("type") == "json_invalid" and error.get("ctx"):
            item["msg"] = f"malformed JSON: {error['ctx'].get('error')} at character " \
                          f"{item['loc'][-1]}"
    return JSONResponse(problem(422, detail), status_code=422, media_type=PROBLEM_JSON)


async def _unknown_map(request: Request, exc: UnknownMapError) -> JSONResponse:
    return _response(404, ["body", "map_id"], str(exc), "not_found")


async def _parameter_error(request: Request, exc: ParameterError) -> JSONResponse:
    return _response(422, ["body", "params"], str(exc), "parameter_error")


async def _map_error(request: Request, exc: MapError) -> JSONResponse:
    return _response(422, ["body", "map"], str(exc), "map_error")


async def _no_path(request: Request, exc: NoPathError) -> JSONResponse:
    message = str(exc)
    field = next((name for name in ("start", "goal") if message.startswith(name)), None)
    return _response(422, ["body", field] if field else ["body"], message, "no_path")


async def _start_goal(request: Request, exc: StartGoalError) -> JSONResponse:
    return _response(422, ["body", exc.field], str(exc), exc.code)


async def _store_unavailable(request: Request, exc: StoreUnavailable) -> JSONResponse:
    response = _response(503, [exc.component], str(exc), "store_unavailable")
    response.headers["Retry-After"] = "5"
    return response


async def _value_error(request: Request, exc: ValueError) -> JSONResponse:
    return _response(422, ["body"], str(exc) or type(exc).__name__, "value_error")


async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    if exc.status_code == 400 and exc.detail == "There was an error parsing the body":
        return _response(400, ["body"], "malformed request body: not UTF-8 encoded JSON",
                         "body_invalid")
    if exc.status_code == 405:
        allowed = _allowed_methods(request)
        response = _response(405, [], f"{request.method} is not allowed on "
                                      f"{request.url.path}; allowed: {', '.join(allowed)}",
                             "method_not_allowed")
        response.headers["Allow"] = ", ".join(allowed)
        return response
    response = _response(exc.status_code, [], str(exc.detail), "http_error")
    if exc.headers:
        response.headers.update(exc.headers)
    return response


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route serves at this path (Starlette names only the first matching
    route's), from the app's routes: also the pages outside the schema (``/``, ``/docs``,
    the static files)."""
    from starlette.routing import Match, Mount

    # the app's own scope (a mounted app's 405 comes with the mount's root_path)
    base = {**request.scope, "root_path": request.scope.get("app_root_path", "")}
    routes = request.app.router.routes
    methods = set()
    if any(isinstance(r, Mount) and r.matches(base)[0] is Match.FULL for r in routes):
        methods.update(("GET", "HEAD"))  # the docs' static files (StaticFiles)
    for method in ("DELETE", "GET", "HEAD", "OPTIONS", "PATCH", "POST", "PUT"):
        scope = {**base, "method": method}
        if any(not isinstance(route, Mount) and route.matches(scope)[0] is Match.FULL
               for route in routes):
            methods.add(method)
    return sorted(methods)


async def _server_error(request: Request, exc: Exception) -> JSONResponse:
    # No trace, path or value: what failed is in the server's log, not in the answer.
    return _response(500, [], "internal error: the request could not be answered; it has "
                              "been logged", "internal_error")


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers above on ``app``."""
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(UnknownMapError, _unknown_map)
    app.add_exception_handler(ParameterError, _parameter_error)
    app.add_exception_handler(NoPathError, _no_path)
    app.add_exception_handler(MapError, _map_error)
    app.add_exception_handler(StartGoalError, _start_goal)
    app.add_exception_handler(StoreUnavailable, _store_unavailable)
    app.add_exception_handler(ValueError, _value_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _server_error)
