"""``GET /maps``, ``GET /maps/{map_id}``, ``POST /maps``."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Request, Response

from ..errors import BODY_ERRORS, ApiError
from ..models import InlineMap, MapInfo, MapList
from ..service import grid_from_inline, map_info
from ..state import UnknownMapError, content_id

router = APIRouter(prefix="/maps", tags=["maps"])

_NOT_FOUND = {404: {**BODY_ERRORS[404], "description": "unknown map id"},
              422: BODY_ERRORS[422]}


@router.get("", response_model=MapList, responses={422: BODY_ERRORS[422]},
            summary="Registered maps (metadata), a page at a time: bundled maps first")
def list_maps(request: Request,
              limit: Annotated[int, Query(ge=1, le=1000, description="maps per page")] = 100,
              cursor: Annotated[str, Query(max_length=200, description=(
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


@router.post("", response_model=MapInfo, status_code=201, responses={
    200: {"description": "already registered (same content, same id)", "model": MapInfo},
    **{k: v for k, v in BODY_ERRORS.items() if k != 404}},
    summary="Register an inline map; returns its content-derived id")
def register_map(request: Request, response: Response, body: InlineMap) -> MapInfo:
    """Occupancy rows (row 0 = lowest y) or a base64 PNG, resolution, origin, optional
    start / goal / moving obstacles. The id is `sha256-<16 hex>` of the content, so posting
    the same map again returns the same id (200 instead of 201). Server-side memory for
    posted maps is bounded; the least recently used are dropped (then post again)."""
    registry = request.app.state.maps
    grid = grid_from_inline(body)
    existed = content_id(grid) in registry
    map_id = registry.add(grid, evictable=True)
    if existed:
        response.status_code = 200
    return map_info(registry, map_id, grid)
