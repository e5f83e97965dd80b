"""JSON request bodies that can carry a whole map, parsed off the event loop when large.

FastAPI decodes and validates a declared body model on the event loop, which holds the
GIL for the whole body (about a second for a 17 MiB map) and stalls every other request,
``/health`` included. The routes that take a map (``POST /maps``, ``/plan``, ``/step``,
``/simulate``, ``POST /sessions``) read their body with :func:`json_body` instead: a body
over :data:`PARSE_IN_PROCESS_BYTES` is validated, and its map built and encoded, in the
app's parse process (:class:`~app.api.budget.ParsePool`); a smaller one is validated in
place, as FastAPI would. The pydantic model stays the route's documented request body
(:func:`request_body`, :data:`BODY_MODELS`).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

from mcdwa.maps.formats import load_nav2_upload
from mcdwa.maps.grid import MapError

from . import limits
from .errors import ApiError
from .models import (
    InlineMap,
    PlanRequest,
    SessionCreate,
    SessionGoal,
    SessionStepRequest,
    SimulateRequest,
    StepRequest,
)
from .service import check_map_points, grid_from_inline
from .store import encode_map

# A body this large is parsed in the parse process (about 6 ms of validation on the loop).
PARSE_IN_PROCESS_BYTES = 1 << 18

# The request models read by json_body; main._openapi puts them in the schema's components.
BODY_MODELS = (InlineMap, PlanRequest, StepRequest, SimulateRequest, SessionCreate,
               SessionStepRequest, SessionGoal)


@dataclass(frozen=True)
class Parsed:
    """A validated body. ``encoded`` is its map as :func:`~app.api.store.encode_map` bytes
    when it was built in the parse process (``body.map`` is then None), else None."""

    body: Any
    encoded: tuple[bytes, bytes] | None = None


def parse_body(model: type[BaseModel], raw: bytes, build_map: bool) -> tuple:
    """``raw`` as ``model`` -> ``("ok", body, encoded)``, ``("invalid", errors)`` or
    ``("error", status, loc, msg, kind)``: plain values, so that it can run in another
    process. With ``build_map``, the map (the body itself for InlineMap) is built and
    encoded here, and left out of the returned body."""
    try:
        body = model.model_validate_json(raw)
        spec = body if isinstance(body, InlineMap) else getattr(body, "map", None)
        if not build_map or spec is None:
            return ("ok", body, None)
        encoded = encode_map(grid_from_inline(spec))
        return ("ok", None if spec is body else body.model_copy(update={"map": None}), encoded)
    except ValidationError as exc:
        return ("invalid", _errors(exc, raw))
    except ApiError as exc:
        return ("error", exc.status, exc.loc, exc.msg, exc.kind)
    except ValueError as exc:  # MapError included: the core refused the map
        return ("error", 422, ["body", *([] if model is InlineMap else ["map"])], str(exc),
                "map_error")


def parse_upload(yaml_bytes: bytes, image: bytes, label: str) -> tuple:
    """A Nav2 map upload (YAML text and image bytes) read by map_server's rules
    (:func:`~mcdwa.maps.formats.load_nav2_upload`) -> ``("ok", None, encoded)`` or
    ``("error", status, loc, msg, kind)``, like :func:`parse_body`: it runs in the parse
    process, so a YAML that takes long to read holds neither the event loop nor a thread
    of the server, and is stopped at the parse time limit."""
    try:
        text = yaml_bytes.decode("utf-8")
    except UnicodeDecodeError:
        return ("error", 422, ["body", "yaml"], "the map YAML is not UTF-8 text", "invalid_yaml")
    try:
        grid = load_nav2_upload(text, image, name=label, max_obstacles=limits.MAX_OBSTACLES)
        check_map_points(grid, ["body", "yaml"])
    except ApiError as exc:
        return ("error", exc.status, exc.loc, exc.msg, exc.kind)
    except MapError as exc:
        where = "image" if "cannot load the image" in str(exc) else "yaml"
        return ("error", 422, ["body", where], str(exc), "map_error")
    return ("ok", None, encode_map(grid))


def _errors(exc: ValidationError, raw: bytes) -> list[dict]:
    """FastAPI's error list: ``loc`` from ``body``; malformed JSON at its character offset."""
    errors = exc.errors(include_url=False)
    if errors and errors[0]["type"] == "json_invalid":
        return [_json_invalid(raw, str(errors[0].get("ctx", {}).get("error", "")))]
    return [{"loc": ["body", *(part if isinstance(part, int | str) else str(part)
                               for part in e["loc"])],
             "msg": e["msg"], "type": e["type"]} for e in errors]


_AT = re.compile(r"at line (\d+) column (\d+)$")


def _json_invalid(raw: bytes, reason: str) -> dict:
    """The error item of malformed JSON, at its character offset.

    Python's decoder gives the offset of the usual mistakes; nesting deeper than pydantic's
    parser allows (about 200 levels; the schema's deepest field is 3) is reported at the
    line and column pydantic names: ``json.loads`` would recurse on it (``RecursionError``
    past about 1000 levels), and nothing this API takes nests that deep.
    """
    if "recursion limit" not in reason:
        try:
            json.loads(raw)
        except (ValueError, UnicodeDecodeError) as error:
            position = getattr(error, "pos", getattr(error, "start", 0))
            return {"loc": ["body", position], "msg": "JSON decode error",
                    "type": "json_invalid", "ctx": {"error": getattr(error, "msg", str(error))}}
        except RecursionError:
            pass
    match = _AT.search(reason)
    position = 0
    if match:
        line, column = int(match[1]), int(match[2])
        lines = raw.split(b"\n", line - 1)
        position = sum(len(part) + 1 for part in lines[:line - 1]) + max(column - 1, 0)
    text = ("the JSON nests deeper than the parser's limit (about 200 levels of arrays and "
            "objects)" if "recursion limit" in reason else reason or "malformed JSON")
    return {"loc": ["body", position], "msg": "JSON decode error", "type": "json_invalid",
            "ctx": {"error": text}}


async def read_json_body(request: Request, model: type[BaseModel]) -> Parsed:
    """The request's body as ``model``: in the parse process past PARSE_IN_PROCESS_BYTES."""
    raw = await request.body()
    if len(raw) > PARSE_IN_PROCESS_BYTES:
        parsed = await request.app.state.parse.run(parse_body, model, raw, True)
    else:
        parsed = parse_body(model, raw, False)
    if parsed[0] == "invalid":
        raise RequestValidationError(parsed[1])
    if parsed[0] == "error":
        raise ApiError(*parsed[1:])
    return Parsed(parsed[1], parsed[2])


def json_body(model: type[BaseModel]) -> Any:
    """A dependency giving the route's :class:`Parsed` body of ``model``."""

    async def read(request: Request) -> Parsed:
        return await read_json_body(request, model)

    return Depends(read)


def request_body(model: type[BaseModel]) -> dict:
    """``openapi_extra`` documenting ``model`` as the route's JSON request body."""
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": f"#/components/schemas/{model.__name__}"}}}}}
