"""Controller sessions: the server keeps the path, the command history and obstacle tracks.

Nav2's split: ``POST /sessions`` plans the global path once; each
``POST /sessions/{id}/step`` runs one planning cycle against it and re-plans only when
the robot has left the path's corridor (or on ``POST /sessions/{id}/goal``). Sessions
live in the worker process that created them (pin a client to it, see docs/API.md),
expire after ``idle_s`` seconds without a request, and at most ``capacity`` exist.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcdwa.dwa.planners import Controller, Planner
from mcdwa.geometry import project_onto_polyline
from mcdwa.maps.grid import GridMap

from . import limits
from .errors import ApiError

DEFAULT_IDLE_S = 600.0  # s without a request before a session is dropped
DEFAULT_CAPACITY = 256  # sessions per worker process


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
    created: float = field(default_factory=time.monotonic)
    touched: float = field(default_factory=time.monotonic)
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

    def info(self) -> dict[str, Any]:
        now = time.monotonic()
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
    """Thread-safe id -> Session with idle expiry and a cap.

    Parameters
    ----------
    idle_s : float
        Seconds without a request after which a session is dropped, > 0.
    capacity : int
        Most sessions at once, >= 1; creating one more is a 503.
    """

    def __init__(self, *, idle_s: float = DEFAULT_IDLE_S,
                 capacity: int = DEFAULT_CAPACITY) -> None:
        if not idle_s > 0:
            raise ValueError(f"session idle_s = {idle_s!r} must be > 0 seconds")
        if capacity < 1:
            raise ValueError(f"session capacity = {capacity!r} must be >= 1")
        self.idle_s, self.capacity = float(idle_s), int(capacity)
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def _expire(self, now: float) -> None:
        for key in [k for k, s in self._sessions.items() if now - s.touched > self.idle_s]:
            del self._sessions[key]

    def __len__(self) -> int:
        with self._lock:
            self._expire(time.monotonic())
            return len(self._sessions)

    def add(self, **fields: Any) -> Session:
        with self._lock:
            self._expire(time.monotonic())
            if len(self._sessions) >= self.capacity:
                raise ApiError(503, [], f"{len(self._sessions)} sessions are open, the limit "
                                        f"is {self.capacity} (session capacity); end one with "
                                        "DELETE /sessions/{id} or wait for idle ones to expire "
                                        f"({self.idle_s:g} s)", "session_limit",
                               headers={"Retry-After": "10"})
            session = Session(id=secrets.token_urlsafe(16), **fields)
            self._sessions[session.id] = session
            return session

    def get(self, session_id: str) -> Session:
        with self._lock:
            now = time.monotonic()
            self._expire(now)
            session = self._sessions.get(session_id)
            if session is None:
                raise ApiError(404, ["path", "session_id"],
                               f"no session {session_id!r} in this worker: it never existed, "
                               f"was deleted or expired after {self.idle_s:g} s idle",
                               "not_found")
            session.touched = now
            return session

    def delete(self, session_id: str) -> None:
        self.get(session_id)
        with self._lock:
            self._sessions.pop(session_id, None)
