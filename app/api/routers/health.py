"""``GET /health``, ``GET /limits`` and the landing page ``GET /``."""

from __future__ import annotations

import html

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from mcdwa import __version__
from mcdwa.dwa.planners import PLANNER_NAMES

from .. import limits
from ..models import Health

router = APIRouter(tags=["service"])

@router.get("/health", response_model=Health, summary="Liveness and a short inventory")
def health(request: Request) -> Health:
    return Health(status="ok", version=__version__, maps=request.app.state.maps.count(),
                  planners=list(PLANNER_NAMES))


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
