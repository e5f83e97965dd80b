"""Controller sessions: the server keeps the path, the command history and obstacle tracks.

Nav2's split: ``POST /sessions`` plans the global path once; each
``POST /sessions/{id}/step`` runs one planning cycle against it and re-plans only when
the robot has left the path's corridor (or on ``POST /sessions/{id}/goal``). Sessions
live in the worker process that created them (pin a client to it, see docs/API.md),
expire after ``idle_s`` seconds without a request, and at most ``capacity`` exist.
"""

from __future__ import annotations

import asyncio
import secrets
import threading
import time
import weakref
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcdwa.dwa.planners import Controller, Planner
from mcdwa.geometry import project_onto_polyline
from mcdwa.maps.grid import GridMap

from . import limits
from .errors import ApiError

DEFAULT_IDLE_S = 600.0  # s without a step or goal before a session is dropped
DEFAULT_CAPACITY = 256  # sessions per worker process
DEFAULT_MAX_BYTES = 1 << 30  # estimated memory of the sessions and their maps, per worker
DEFAULT_PER_CLIENT = 16  # sessions one client address may hold


@dataclass
class Session:
    """One robot's controller state (all of it guarded by ``lock``)."""

    id: str
    map_id: str
    grid: GridMap
    planner: Planner
    goal: np.ndarray  # (2,), m
    vertices: np.ndarray  # (V, 2) polyline, m
    path: np.ndarray  # (M, 2) the resampled path followed, m
    corridor: float  # m; farther from the path re-plans
    history: deque = field(default_factory=lambda: deque(maxlen=limits.MAX_HISTORY))
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    last_position: np.ndarray | None = None
    steps: int = 0
    replans: int = 0
    fallbacks: int = 0
    distance: float = 0.0  # m travelled between reported states
    step_seconds: float = 0.0  # s of planning over all steps
    client: str = ""  # the address that created it (the per-client quota)
    robot: str | None = None  # the robot profile name the planner was built on
    planner_spec: Any = None  # the request's planner (a name or a preset dict) and params:
    params: dict = field(default_factory=dict)  # what rebuilds the planner in another worker
    version: int = 0  # commits so far (a shared store refuses a stale one)
    path_version: int = 1
    created: float = field(default_factory=time.time)  # wall clock: shared between workers
    touched: float = field(default_factory=time.time)
    lock: threading.Lock = field(default_factory=threading.Lock)
    controller: Controller | None = None  # the planner's term instances (state across steps)
    navigator: Any = None  # a mcdwa.nav.Navigator around the controller, or None

    def __post_init__(self) -> None:
        if self.controller is None:
            self.controller = self.planner.controller()

    def off_corridor(self, position: np.ndarray) -> bool:
        # one point: project_onto_polyline's segment-vectorised form (polyline_distance
        # loops over the segments, which pays off only for batches of points)
        return float(project_onto_polyline(position[:2], self.vertices)[0]) > self.corridor

    def track_obstacles(self, obstacles: np.ndarray | None) -> np.ndarray:
        """The reported obstacles, or the last ones moved on at their velocity for one dt."""
        if obstacles is None:
            moved = self.obstacles.copy()
            moved[:, :2] += moved[:, 2:4] * self.planner.params.dt
            self.obstacles = moved
        else:
            self.obstacles = obstacles
        return self.obstacles

    def own_bytes(self) -> int:
        """Memory of the session's own arrays (its map is counted once per map)."""
        return int(self.path.nbytes + self.vertices.nbytes) + 16 * 1024  # + history, tracks

    def info(self) -> dict[str, Any]:
        now = time.time()
        return {"id": self.id, "map_id": self.map_id, "planner": self.planner.name,
                "goal": self.goal.tolist(), "path": self.vertices.tolist(),
                "corridor": self.corridor, "history": [list(row) for row in self.history],
                "obstacles": self.obstacles.tolist(),
                "metrics": {"steps": self.steps, "replans": self.replans,
                            "fallbacks": self.fallbacks, "distance": self.distance,
                            "mean_step_ms": 1e3 * self.step_seconds / self.steps
                            if self.steps else None,
                            "age_s": now - self.created, "idle_s": now - self.touched},
                "navigator": "none" if self.navigator is None else self.navigator.config.name,
                "navigation": None if self.navigator is None
                else self.navigator.record.to_dict()}


class SessionStore:
    """Thread-safe id -> Session with idle expiry, a cap in sessions and in bytes, and a
    per-client quota.

    Memory is estimated as each session's own arrays plus, once per map, the decoded map
    the sessions share (:func:`~app.api.state.grid_bytes`: sessions on one map content
    hold one copy of it and its clearance tables).

    Parameters
    ----------
    idle_s : float
        Seconds without a step or goal after which a session is dropped, > 0 (reading a
        session's state does not keep it alive).
    capacity : int
        Most sessions at once, >= 1; creating one more is a 503.
    max_bytes : int
        Most estimated memory of the sessions and their maps; a session that would pass it
        is a 503.
    per_client : int
        Most sessions one client address holds; one more is a 429.
    """

    def __init__(self, *, idle_s: float = DEFAULT_IDLE_S, capacity: int = DEFAULT_CAPACITY,
                 max_bytes: int = DEFAULT_MAX_BYTES, per_client: int = DEFAULT_PER_CLIENT) -> None:
        if not idle_s > 0:
            raise ValueError(f"session idle_s = {idle_s!r} must be > 0 seconds")
        if capacity < 1:
            raise ValueError(f"session capacity = {capacity!r} must be >= 1")
        if max_bytes < 1 or per_client < 1:
            raise ValueError(f"session max_bytes = {max_bytes!r} and per_client = "
                             f"{per_client!r} must be >= 1")
        self.idle_s, self.capacity = float(idle_s), int(capacity)
        self.max_bytes, self.per_client = int(max_bytes), int(per_client)
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()
        self._step_locks: weakref.WeakValueDictionary[str, asyncio.Lock] = \
            weakref.WeakValueDictionary()

    shared = False  # sessions live in this process

    def _expire(self, now: float) -> None:
        for key in [k for k, s in self._sessions.items() if now - s.touched > self.idle_s]:
            del self._sessions[key]

    def __len__(self) -> int:
        with self._lock:
            self._expire(time.time())
            return len(self._sessions)

    def step_lock(self, session_id: str) -> asyncio.Lock:
        """The lock one session's steps take in turn (in this process)."""
        with self._lock:
            lock = self._step_locks.get(session_id)
            if lock is None:
                lock = self._step_locks[session_id] = asyncio.Lock()
            return lock

    def commit(self, session: Session, *, path_changed: bool = False) -> None:
        """Keep what a step or goal changed (in this process: the object itself)."""
        session.version += 1
        session.path_version += path_changed

    def _bytes(self, sessions: list[Session]) -> int:
        from .state import grid_bytes

        maps = {id(s.grid): s.grid for s in sessions}
        return sum(s.own_bytes() for s in sessions) + sum(map(grid_bytes, maps.values()))

    def memory(self) -> int:
        """Estimated bytes of the open sessions and their maps."""
        with self._lock:
            return self._bytes(list(self._sessions.values()))

    def add(self, *, client: str = "", **fields: Any) -> Session:
        with self._lock:
            self._expire(time.time())
            expiry = f"end one with DELETE /sessions/{{id}} or wait for idle ones to expire " \
                     f"({self.idle_s:g} s)"
            if len(self._sessions) >= self.capacity:
                raise ApiError(503, [], f"{len(self._sessions)} sessions are open, the limit "
                                        f"is {self.capacity} (session capacity); {expiry}",
                               "session_limit", headers={"Retry-After": "10"})
            mine = sum(1 for s in self._sessions.values() if s.client == client)
            if mine >= self.per_client:
                raise ApiError(429, [], f"this client holds {mine} sessions, the limit per "
                                        f"client is {self.per_client} (sessions per client); "
                                        f"{expiry}", "session_quota",
                               headers={"Retry-After": "10"})
            session = Session(id=secrets.token_urlsafe(16), client=client, **fields)
            total = self._bytes([*self._sessions.values(), session])
            if total > self.max_bytes:
                raise ApiError(503, [], f"the sessions would hold about {total / 2 ** 20:.0f} "
                                        f"MiB with this one, the limit is "
                                        f"{self.max_bytes / 2 ** 20:.0f} MiB (session memory; "
                                        f"a session on a map others use costs least); {expiry}",
                               "session_limit", headers={"Retry-After": "10"})
            self._sessions[session.id] = session
            return session

    def get(self, session_id: str, *, touch: bool = True) -> Session:
        with self._lock:
            now = time.time()
            self._expire(now)
            session = self._sessions.get(session_id)
            if session is None:
                raise ApiError(404, ["path", "session_id"],
                               f"no session {session_id!r} in this worker: it never existed, "
                               f"was deleted or expired after {self.idle_s:g} s idle",
                               "not_found")
            if touch:
                session.touched = now
            return session

    def delete(self, session_id: str) -> None:
        self.get(session_id, touch=False)
        with self._lock:
            self._sessions.pop(session_id, None)
