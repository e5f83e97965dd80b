"""``GET /maps``, ``GET /maps/{map_id}``, ``POST /maps``."""

from __future__ import annotations

from pathlib import PurePath
from typing import Annotated

from fastapi import APIRouter, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from mcdwa.maps.grid import GridMap

from .. import limits
from ..body import Parsed, parse_upload, read_json_body
from ..errors import BODY_ERRORS, ApiError
from ..models import InlineMap, MapInfo, MapList
from ..service import built_grid, map_info
from ..state import UnknownMapError, content_id

router = APIRouter(prefix="/maps", tags=["maps"])

_UNAVAILABLE = {503: {"description": "the map store cannot be reached (`store_unavailable`), "
                                     "or the parse process is restarting or took longer than "
                                     "`parse_time_limit_s`; with `Retry-After`"}}
_NOT_FOUND = {404: {**BODY_ERRORS[404], "description": "unknown map id"},
              422: BODY_ERRORS[422], **_UNAVAILABLE}


@router.get("", response_model=MapList, responses={422: BODY_ERRORS[422], **_UNAVAILABLE},
            summary="Registered maps (metadata), a page at a time: bundled maps first")
def list_maps(request: Request,
              limit: Annotated[int, Query(ge=1, le=1000, description="maps per page")] = 100,
              cursor: Annotated[str, Query(max_length=200, pattern=r"^([bps]:.*)?$", description=(
                  "`next_cursor` of the previous page; empty for the first"))] = "",
              ) -> MapList:
    """Bundled maps (by name), then maps pinned by this process (the viewer's), then posted
    maps (by id); `next_cursor` is null on the last page."""
    registry = request.app.state.maps
    try:
        ids, next_cursor = registry.page(limit, cursor)
    except ValueError as exc:
        raise ApiError(422, ["query", "cursor"], str(exc), "invalid_cursor") from None
    maps = []
    for map_id in ids:
        try:
            maps.append(map_info(registry, map_id))
        except UnknownMapError:  # dropped by the store since it was listed
            continue
    return MapList(maps=maps, next_cursor=next_cursor)


@router.get("/{map_id}", response_model=MapInfo, responses=_NOT_FOUND,
            summary="One map's metadata (and its occupancy grid on request)")
def get_map(request: Request,
            map_id: Annotated[str, Path(max_length=100, examples=["moving_00"])],
            include_grid: Annotated[bool, Query(description="add the occupancy rows")] = False,
            ) -> MapInfo:
    registry = request.app.state.maps
    try:
        grid = registry.get(map_id)
    except UnknownMapError as exc:
        raise ApiError(404, ["path", "map_id"], str(exc), "not_found") from None
    return map_info(registry, map_id, grid, include_grid=include_grid)


_UPLOAD = {"required": True, "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/InlineMap"}},
    "multipart/form-data": {"schema": {
        "type": "object", "required": ["yaml", "image"], "additionalProperties": False,
        "properties": {
            "yaml": {"type": "string", "contentMediaType": "application/yaml",
                     "description": "a nav2_map_server map YAML (resolution in m/cell, origin "
                                    "[x, y, yaw] in m and rad, negate, occupied_thresh, "
                                    "free_thresh, mode; optional name, start, goal, "
                                    "moving_obstacles); its `image` field is not read"},
            "image": {"type": "string", "format": "binary",
                      "description": "the map image (PGM, PNG or BMP; top row = highest y)"}}}}}}


@router.post("", response_model=MapInfo, status_code=201, responses={
    200: {"description": "already registered (same content, same id)", "model": MapInfo},
    **{k: v for k, v in BODY_ERRORS.items() if k != 404}, **_UNAVAILABLE},
    openapi_extra={"requestBody": _UPLOAD},
    summary="Register a map (inline JSON, or a Nav2 YAML + image upload); its content id")
async def register_map(request: Request, response: Response) -> MapInfo:
    """JSON: occupancy rows (row 0 = lowest y) or a base64 PNG, resolution, origin, optional
    start / goal / moving obstacles. Or `multipart/form-data` with the parts `yaml` (a
    nav2_map_server map YAML) and `image` (its PGM, PNG or BMP), read by map_server's rules;
    no path named in the YAML is opened. The id is `sha256-<16 hex>` of the content, so
    posting the same map again returns the same id (200 instead of 201). A start or goal in
    an obstacle is refused. The store is bounded by bytes; the least recently used maps are
    dropped (then post again)."""
    state = request.app.state
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media == "multipart/form-data":
        grid: GridMap | Parsed = await _nav2_upload(request)
    else:
        grid = await read_json_body(request, InlineMap)
    return await run_in_threadpool(_register, state.maps, grid, response)


def _register(registry, source: GridMap | Parsed, response: Response) -> MapInfo:
    grid = source if isinstance(source, GridMap) else built_grid(source.encoded, source.body)
    existed = content_id(grid) in registry
    map_id = registry.add(grid, evictable=True)
    if existed:
        response.status_code = 200
    return map_info(registry, map_id, grid)


async def _nav2_upload(request: Request) -> GridMap:
    async with request.form(max_files=2, max_fields=2) as form:
        parts = {}
        for name in ("yaml", "image"):
            part = form.get(name)
            if isinstance(part, UploadFile):
                parts[name] = (part.filename, await part.read())
            elif name == "yaml" and isinstance(part, str):  # a text field: the YAML itself
                parts[name] = (None, part.encode("utf-8"))
            else:
                raise ApiError(422, ["body", name], f"the multipart part {name!r} is missing"
                                                    + (" or not a file" if part else "")
                                                    + ": send `yaml` (the map YAML) and "
                                                    "`image` (its PGM, PNG or BMP file)",
                               "missing")
    if len(parts["yaml"][1]) > limits.MAX_YAML_BYTES:
        raise ApiError(422, ["body", "yaml"], f"the map YAML has {len(parts['yaml'][1])} bytes, "
                                              f"more than the limit of {limits.MAX_YAML_BYTES} "
                                              "(max_yaml_bytes)", "limit_exceeded")
    label = PurePath(parts["yaml"][0] or "upload.yaml").stem[:100] or "upload"
    parsed = await request.app.state.parse.run(parse_upload, parts["yaml"][1], parts["image"][1],
                                               label)
    if parsed[0] == "error":
        raise ApiError(*parsed[1:])
    return built_grid(parsed[2], None)
