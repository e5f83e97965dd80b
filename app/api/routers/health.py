"""``GET /health``, ``GET /limits`` and the landing page ``GET /``."""

from __future__ import annotations

import html

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from mcdwa import __version__
from mcdwa.dwa.planners import PLANNER_NAMES

from .. import limits
from ..errors import _example
from ..models import Health

router = APIRouter(tags=["service"])

@router.get("/health", response_model=Health, summary="Liveness and a short inventory",
            responses={503: {"description": "a part the service needs is down (the map "
                                            "store): the problem's `loc` names it",
                             "content": _example(503, ["store"], "the map store "
                                                 "redis://127.0.0.1:6379/0 cannot be reached "
                                                 "(ConnectionError)", "store_unavailable")}})
def health(request: Request) -> Health:
    """200 while every part works; 503 with `Retry-After` naming the part that is down
    (the map store, e.g. Redis)."""
    state = request.app.state
    maps = state.maps.count()  # StoreUnavailable: the 503 names the store
    kind = type(state.maps.store).__name__.removesuffix("Store").lower()
    return Health(status="ok", version=__version__, maps=maps, planners=list(PLANNER_NAMES),
                  components={"store": "ok", "parse": state.parse.status}, store=kind)


@router.get("/limits", summary="The request limits this server enforces",
            response_model=dict[str, int | float])
def get_limits() -> dict[str, int | float]:
    """Sizes (bytes, cells, counts) and magnitudes (m, m/s, rad); see docs/API.md."""
    return {name.lower(): value for name, value in vars(limits).items()
            if name.startswith("MAX_") and isinstance(value, int | float)}


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
def landing(request: Request) -> HTMLResponse:
    # static/index.html, package data: a missing file is a packaging bug, so no fallback page.
    text = (request.app.state.static_dir / "index.html").read_text(encoding="utf-8")
    viewer_url = request.app.state.viewer_url
    link = (f'<p class="viewer"><a href="{html.escape(viewer_url, quote=True)}">Open the 3D '
            f'viewer</a> ({html.escape(viewer_url)})</p>' if viewer_url else
            '<p class="viewer muted">No viewer attached (start both with '
            '<code>mcdwa serve</code>).</p>')
    return HTMLResponse(text.replace("{{viewer_link}}", link))
