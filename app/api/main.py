"""App factory: routers, shared state in ``app.state``, error handlers, body-size limit."""

from __future__ import annotations

import functools
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from importlib import resources
from pathlib import Path

import anyio
from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse
from fastapi_offline import FastAPIOffline
from pydantic.json_schema import models_json_schema

from mcdwa import __version__
from mcdwa.dwa.robots import registered_name

from . import limits
from .body import BODY_MODELS
from .budget import ParsePool, PathPool, WorkPool
from .errors import BODY_ERRORS, install_error_handlers
from .middleware import BodySizeLimit, TrustedHosts
from .models import Problem
from .routers import health, maps, planners, planning, scene, sessions
from .sessions import (
    DEFAULT_CAPACITY,
    DEFAULT_IDLE_S,
    DEFAULT_MAX_BYTES,
    DEFAULT_PER_CLIENT,
    SessionStore,
)
from .state import MapRegistry
from .store import DirectoryStore, MapStore, RedisStore, open_store


def _static_dir() -> Path:
    """The landing page folder: the package data ``app.static`` (the repo's top-level
    static/), or the static/ next to this source tree when it is not the installed one."""
    try:
        return Path(str(resources.files("app.static")))  # a folder on disk (no zip imports)
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "static"


STATIC_DIR = _static_dir()

DESCRIPTION = """\
The mcdwa planner core over HTTP: A* global paths, one DWA / MC-DWA planning
cycle with every candidate's score terms, whole simulated episodes.

Stateless: everything a request needs is in its body, or referenced by a map
id the server already holds (bundled maps by name, inline maps registered with
`POST /maps` by a content-derived id). The same request always gets the same
answer. Errors are `{"detail": [{"loc": [...], "msg": "...", "type": "..."}]}`
with `loc` naming the offending field. Limits: see `GET /limits`.
"""


def create_app(*, maps_dir: str | Path | None = None,
               scene_provider: Callable[[], dict] | None = None,
               viewer_url: str | None = None, store: MapStore | None = None,
               plan_time_limit_s: float = limits.PLAN_TIME_LIMIT_S,
               simulate_time_limit_s: float = limits.SIMULATE_TIME_LIMIT_S,
               session_idle_s: float = DEFAULT_IDLE_S,
               session_capacity: int = DEFAULT_CAPACITY,
               session_bytes: int = DEFAULT_MAX_BYTES,
               sessions_per_client: int = DEFAULT_PER_CLIENT,
               allowed_hosts: Sequence[str] | None = None,
               body_read_timeout_s: float = limits.BODY_READ_TIMEOUT_S,
               step_threads: int = limits.SESSION_STEP_THREADS,
               parse_time_limit_s: float = limits.PARSE_TIME_LIMIT_S,
               path_process: bool = True,
               shared_sessions: bool | None = None,
               robot: str | None = None) -> FastAPI:
    """Build the REST app.

    Parameters
    ----------
    maps_dir : path, optional
        Folder of bundled map YAML files (default ``mcdwa.maps.bundled.bundled_maps_dir()``).
    scene_provider : callable returning dict, optional
        The viewer's current scene, served at ``GET /scene``.
    viewer_url : str, optional
        Linked from the landing page ``/``.
    store : MapStore, optional
        Where posted maps go (:mod:`app.api.store`); default an in-process
        :class:`~app.api.store.MemoryStore`. Give a DirectoryStore or RedisStore to
        share maps between worker processes.
    plan_time_limit_s, simulate_time_limit_s : float
        Seconds of work allowed to ``/plan``, ``/step`` and the session routes, and to
        ``/simulate``; 503 beyond (``app.api.budget``).
    session_idle_s, session_capacity : float, int
        Controller sessions expire after this many seconds without a step or goal; at most
        this many exist.
    session_bytes, sessions_per_client : int
        Most estimated memory of the sessions and their (shared) maps, 503 beyond; most
        sessions one client address holds, 429 beyond (:class:`~app.api.sessions.SessionStore`).
    allowed_hosts : sequence of str, optional
        Host header values served (``*.example.org`` wildcards, ``[::1]`` for IPv6;
        :class:`~app.api.middleware.TrustedHosts`); others get 400, so a DNS-rebinding
        page cannot drive a local server.
        None: no check (``mcdwa api`` and ``mcdwa serve`` pass their ``--allowed-hosts``).
    body_read_timeout_s : float
        Seconds to receive a request body (408 beyond).
    step_threads : int
        Session steps that run at once (the others queue). The cycle is CPU work that
        holds the GIL most of the time: on this 2-core machine 4 clients reach about 340
        steps/s with 1 thread and about 230 with one thread per client, which spend the
        difference contending for the GIL (``benchmarks/api_latency.py``).
    parse_time_limit_s : float
        Seconds the parse process may spend on one large body or map upload; past it the
        child is killed and restarted, and the answer is a 503 (``app.api.budget.ParsePool``).
    path_process : bool
        Plan global paths (``/plan``, ``/step`` without a path, the sessions' paths) in a
        process of their own (:class:`~app.api.budget.PathPool`), so that a long search
        does not hold the GIL other clients' cycles need; False: in the work pool's threads.
    shared_sessions : bool, optional
        Keep controller sessions in the shared store (:mod:`app.api.shared_sessions`), so
        that every worker process serves every session; None: when ``store`` is a
        DirectoryStore or a RedisStore (not the default in-process MemoryStore).
    robot : str, optional
        The robot profile (name or profile file, registered here) of requests that name
        none (``mcdwa api --robot``); None: the preset's, else Table I.

    Returns
    -------
    fastapi.FastAPI
        ``app.state.maps`` is the :class:`~app.api.state.MapRegistry`
        (available right away, also before startup).
    """
    if int(step_threads) < 1:
        raise ValueError(f"step_threads must be >= 1, got {step_threads!r}")
    if maps_dir is None:
        from mcdwa.maps.bundled import bundled_maps_dir

        maps_dir = bundled_maps_dir()
    work, parse = WorkPool(), ParsePool(parse_time_limit_s)
    paths = PathPool(plan_time_limit_s) if path_process else None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        work.shutdown()
        parse.shutdown()
        if paths is not None:
            paths.shutdown()

    # Swagger UI and ReDoc from the fastapi-offline package's files, not a CDN.
    app = FastAPIOffline(title="mcdwa planning service", version=__version__,
                         description=DESCRIPTION, lifespan=lifespan, redoc_url=None)
    _install_redoc(app)
    app.state.work, app.state.parse, app.state.paths = work, parse, paths
    session_options = dict(idle_s=session_idle_s, capacity=session_capacity,
                           max_bytes=session_bytes, per_client=sessions_per_client)
    app.state.maps = MapRegistry(maps_dir, store=store)
    if shared_sessions is None:  # shared when the maps are: a folder or Redis
        shared_sessions = isinstance(store, DirectoryStore | RedisStore)
    if shared_sessions:
        from .shared_sessions import FolderSessions, RedisSessions, SharedSessionStore

        if isinstance(store, RedisStore):
            backend = RedisSessions(store)
        elif isinstance(store, DirectoryStore):
            backend = FolderSessions(store.root / "sessions")
        else:
            raise ValueError("shared_sessions needs a DirectoryStore or a RedisStore")
        app.state.sessions = SharedSessionStore(backend, app.state.maps, **session_options)
    else:
        app.state.sessions = SessionStore(**session_options)
    app.state.step_limiter = anyio.CapacityLimiter(int(step_threads))
    app.state.time_limits = {"plan": float(plan_time_limit_s),
                             "simulate": float(simulate_time_limit_s)}
    app.state.scene_provider = scene_provider
    app.state.viewer_url = viewer_url
    app.state.static_dir = STATIC_DIR
    app.state.default_robot = None if robot is None else registered_name(robot)
    install_error_handlers(app)
    app.add_middleware(BodySizeLimit, timeout_s=body_read_timeout_s)
    if allowed_hosts is not None:
        app.add_middleware(TrustedHosts, allowed_hosts=list(allowed_hosts))
    app.openapi = lambda: _openapi(app)
    for router in (health.router, planners.router, maps.router, planning.router, scene.router,
                   sessions.router):
        app.include_router(router)
    return app


REDOC_JS = "/docs-assets/redoc.standalone.js"
# The one remote resource of fastapi-offline's ReDoc bundle: the sidebar's "Redocly" logo.
_REDOC_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"


@functools.cache
def _redoc_bundle() -> bytes:
    """fastapi-offline's ReDoc bundle with the logo's remote URL blanked (the image's own
    error handler then hides it), so the page fetches nothing from outside."""
    import fastapi_offline

    bundle = Path(fastapi_offline.__file__).with_name("static") / "redoc.standalone.js"
    return bundle.read_bytes().replace(_REDOC_LOGO, b"")


def _install_redoc(app: FastAPI) -> None:
    """``/redoc`` with the bundle of :func:`_redoc_bundle` (fastapi-offline's own page
    loads the logo from cdn.redoc.ly)."""
    from fastapi.openapi.docs import get_redoc_html
    from fastapi.responses import Response

    @app.get("/redoc", include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_redoc_html(openapi_url=f"{root}{app.openapi_url}",
                              title=f"{app.title} - ReDoc", redoc_js_url=f"{root}{REDOC_JS}",
                              with_google_fonts=False,
                              redoc_favicon_url=f"{root}/static-offline-docs/favicon.png")

    @app.get(REDOC_JS, include_in_schema=False)
    def redoc_js() -> Response:
        return Response(_redoc_bundle(), media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=86400"})


def _openapi(app: FastAPI) -> dict:
    """FastAPI's schema with the Problem model, and every 422 as a problem (FastAPI's own
    default 422 entry describes its validation body, which this API does not send)."""
    if app.openapi_schema is None:
        schema = FastAPI.openapi(app)
        schemas = schema.setdefault("components", {}).setdefault("schemas", {})
        # The bodies json_body reads (FastAPI sees no body parameter on those routes).
        _, bodies = models_json_schema([(model, "validation") for model in BODY_MODELS],
                                       ref_template="#/components/schemas/{model}")
        for name, body_schema in bodies.get("$defs", {}).items():
            schemas.setdefault(name, body_schema)
        schemas["Problem"] = Problem.model_json_schema(
            ref_template="#/components/schemas/{model}")
        schemas.update(schemas["Problem"].pop("$defs", {}))
        for operation in (op for path in schema["paths"].values() for op in path.values()):
            answers = operation.get("responses", {})
            if "422" in answers and "application/json" in answers["422"].get("content", {}):
                answers["422"] = BODY_ERRORS[422]
        for name in ("HTTPValidationError", "ValidationError"):
            schemas.pop(name, None)
        app.openapi_schema = schema
    return app.openapi_schema


def create_app_from_env() -> FastAPI:
    """``create_app`` with the store named by the environment, for uvicorn's worker
    processes (``uvicorn app.api.main:create_app_from_env --factory --workers N``):
    ``MCDWA_STORE`` (``redis://...`` or ``memory``; unset: a folder), ``MCDWA_DATA_DIR``
    (the folder's parent; unset: the user's cache folder), ``MCDWA_STORE_BYTES``,
    ``MCDWA_ALLOWED_HOSTS`` (comma-separated; unset: no Host check), ``MCDWA_APP_OPTIONS``
    (JSON of more ``create_app`` keyword arguments, the default ``robot`` among them)."""
    import json
    import os

    store = open_store(os.environ.get("MCDWA_STORE") or None,
                       data_dir=os.environ.get("MCDWA_DATA_DIR") or None,
                       max_bytes=int(os.environ.get("MCDWA_STORE_BYTES",
                                                    limits.MAX_STORE_BYTES)))
    hosts = os.environ.get("MCDWA_ALLOWED_HOSTS")
    options = json.loads(os.environ.get("MCDWA_APP_OPTIONS") or "{}")
    return create_app(store=store, allowed_hosts=hosts.split(",") if hosts else None, **options)
