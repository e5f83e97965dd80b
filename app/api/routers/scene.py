"""``GET /scene``: the attached viewer's current scene, a ready ``POST /step`` body."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from ..errors import ApiError

router = APIRouter(tags=["viewer"])


@router.get("/scene", response_model=dict[str, Any], responses={
    404: {"description": "no viewer attached"},
    503: {"description": "the attached viewer could not report its scene"}},
    summary="The viewer's current scene")
def scene(request: Request) -> dict[str, Any]:
    """The viewer's map id, planner, parameter overrides, robot state, goal, path, command
    history and obstacles, as a `POST /step` body: posting it returns the viewer's
    decision bit for bit. 404 when the API runs without a viewer (`mcdwa api`)."""
    provider = request.app.state.scene_provider
    if provider is None:
        raise ApiError(404, [], "no viewer is attached to this API server (start it with "
                                "`mcdwa serve` to get one); /scene has nothing to show",
                       "no_viewer")
    try:
        current = provider()
    except Exception as exc:  # the viewer is another component: report, do not crash
        raise ApiError(503, [], f"the viewer could not report its scene: "
                                f"{type(exc).__name__}: {exc}", "viewer_unavailable") from exc
    if not isinstance(current, dict):
        raise ApiError(503, [], f"the viewer's scene is a {type(current).__name__}, not a JSON "
                                "object", "viewer_unavailable")
    return current
