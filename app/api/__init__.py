"""The REST planning service: FastAPI over the mcdwa planner core.

``create_app()`` builds the app (map registry in ``app.state.maps``),
``serve()`` runs it on uvicorn. See docs/API.md for the endpoints and limits.
"""

from __future__ import annotations

from typing import Any

from .main import create_app
from .state import MapRegistry, UnknownMapError, content_id

__all__ = ["MapRegistry", "UnknownMapError", "content_id", "create_app", "serve"]


def serve(*, host: str = "127.0.0.1", port: int = 8000, app: Any = None,
          workers: int = 1) -> None:
    """Run the API on uvicorn until interrupted (blocks).

    Parameters
    ----------
    host : str
        Bind address; 127.0.0.1 (loopback only) by default.
    port : int
        TCP port.
    app : fastapi.FastAPI, optional
        An app from :func:`create_app`; a default one is built if None.
    workers : int
        Worker processes (the API is stateless, so they answer alike); more than
        one needs ``app=None``, as each process builds its own app.
    """
    import uvicorn

    if workers < 1:
        raise ValueError(f"workers = {workers} must be >= 1")
    if workers > 1:
        if app is not None:
            raise ValueError("workers > 1 builds the app in each worker process; pass app=None")
        uvicorn.run("app.api:create_app", factory=True, host=host, port=port, workers=workers,
                    log_level="warning")
        return
    uvicorn.run(app if app is not None else create_app(), host=host, port=port,
                log_level="warning")
