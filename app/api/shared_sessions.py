"""Controller sessions kept in the shared store, so that every worker process serves them.

With ``mcdwa api --workers N`` a client's requests reach any worker (uvicorn has no sticky
routing). :class:`SharedSessionStore` keeps each session in the map store's backend:

* Redis (:class:`RedisSessions`): a hash per session (its record, its version, its path)
  and a sorted set of ids by last use; a step's write is a compare-and-set on the version
  (a Lua script), so two workers never both apply a step to one version;
* a folder (:class:`FolderSessions`, in the map folder): ``<id>.json`` and
  ``<id>.path`` per session, the record read under a shared ``flock`` and
  compare-and-set in place under an exclusive one.

A session's record (planner name or preset and parameters, map id, goal, corridor,
history, obstacle tracks, counters) is a few kB, written on every step; its path
(vertices and followed points, float64) is written only when it changes, and each worker
keeps the paths it has read by (id, path version). The planner is rebuilt from its spec
(memoised), the map read by id from the registry (shared store, decoded once per
worker). A step that finds the version changed under it (the same session stepped on
another connection at the same time) is a 409.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import struct
import tempfile
import threading
import time
from collections import OrderedDict, deque
from pathlib import Path
from typing import Any

import numpy as np

from . import limits
from .errors import ApiError
from .sessions import Session, SessionStore

_SESSION_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
_RECORD_FIELDS = ("id", "client", "map_id", "robot", "planner_spec", "params", "goal",
                  "corridor",
                  "history", "obstacles", "last_position", "steps", "replans", "fallbacks",
                  "distance", "step_seconds", "created", "touched", "path_version")


def pack_path(vertices: np.ndarray, points: np.ndarray) -> bytes:
    vertices = np.ascontiguousarray(vertices, dtype="<f8")
    points = np.ascontiguousarray(points, dtype="<f8")
    return struct.pack("<qq", len(vertices), len(points)) + vertices.tobytes() + points.tobytes()


def unpack_path(blob: bytes) -> tuple[np.ndarray, np.ndarray]:
    count_v, count_p = struct.unpack_from("<qq", blob)
    data = np.frombuffer(blob, dtype="<f8", offset=16)
    return (data[:2 * count_v].reshape(count_v, 2).copy(),
            data[2 * count_v:2 * (count_v + count_p)].reshape(count_p, 2).copy())


def record(session: Session) -> dict[str, Any]:
    """The JSON-able state of ``session`` (its path apart)."""
    out = {name: getattr(session, name) for name in _RECORD_FIELDS}
    out.update(goal=[float(v) for v in session.goal],
               history=[list(map(float, row)) for row in session.history],
               obstacles=np.asarray(session.obstacles, dtype=float).tolist(),
               last_position=None if session.last_position is None
               else [float(v) for v in session.last_position],
               term_state=session.controller.state())  # e.g. Oscillation's flip memory
    return out


class SharedSessionStore(SessionStore):
    """:class:`~app.api.sessions.SessionStore` over a shared backend (same interface).

    Parameters
    ----------
    backend : RedisSessions or FolderSessions
    registry : MapRegistry
        Resolves a session's map id in this worker.
    idle_s, capacity, per_client :
        As :class:`~app.api.sessions.SessionStore`, counted over all workers.
    max_bytes : int
        Bounds this worker's cache of decoded session paths (bytes).
    """

    shared = True

    def __init__(self, backend: Any, registry: Any, **options: Any) -> None:
        super().__init__(**options)
        self.backend, self.registry = backend, registry
        self._paths: OrderedDict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._paths_lock = threading.Lock()

    def __len__(self) -> int:
        self.backend.expire(time.time() - self.idle_s)
        return self.backend.count()

    def memory(self) -> int:
        """Bytes of the session paths this worker keeps decoded."""
        with self._paths_lock:
            return self._path_bytes()

    def _path_bytes(self) -> int:
        return sum(v.nbytes + p.nbytes for v, p in self._paths.values())

    def _remember_path(self, key: tuple[str, int], path: tuple[np.ndarray, np.ndarray]) -> None:
        with self._paths_lock:
            self._paths[key] = path
            self._paths.move_to_end(key)
            while len(self._paths) > 1 and self._path_bytes() > self.max_bytes:
                self._paths.popitem(last=False)

    def add(self, *, client: str = "", **fields: Any) -> Session:
        import secrets

        self.backend.expire(time.time() - self.idle_s)
        expiry = (f"end one with DELETE /sessions/{{id}} or wait for idle ones to expire "
                  f"({self.idle_s:g} s)")
        count = self.backend.count()
        if count >= self.capacity:
            raise ApiError(503, [], f"{count} sessions are open, the limit is {self.capacity} "
                                    f"(session capacity); {expiry}", "session_limit",
                           headers={"Retry-After": "10"})
        mine = self.backend.count_client(client)
        if mine >= self.per_client:
            raise ApiError(429, [], f"this client holds {mine} sessions, the limit per client "
                                    f"is {self.per_client} (sessions per client); {expiry}",
                           "session_quota", headers={"Retry-After": "10"})
        session = Session(id=secrets.token_urlsafe(16), client=client, **fields)
        blob = pack_path(session.vertices, session.path)
        self.backend.create(session.id, json.dumps(record(session)).encode(), blob, client,
                            session.touched)
        self._remember_path((session.id, session.path_version), (session.vertices, session.path))
        return session

    def get(self, session_id: str, *, touch: bool = True) -> Session:
        from .models import PresetIn
        from .service import build_planner
        from .state import UnknownMapError

        missing = ApiError(404, ["path", "session_id"],
                           f"no session {session_id[:100]!r}: it never existed, was deleted or "
                           f"expired after {self.idle_s:g} s without a step", "not_found")
        if _SESSION_ID.fullmatch(session_id) is None:
            raise missing
        loaded = self.backend.load(session_id)
        if loaded is None:
            raise missing
        version, raw = loaded
        data = json.loads(raw)
        if time.time() - data["touched"] > self.idle_s:
            self.backend.delete(session_id)
            raise missing
        spec = data["planner_spec"]
        planner = build_planner(spec if isinstance(spec, str) else PresetIn(**spec),
                                data["params"], data.get("robot"))
        try:
            grid = self.registry.get(data["map_id"])
        except UnknownMapError:
            raise ApiError(404, ["path", "session_id"],
                           f"session {session_id!r}: its map {data['map_id']!r} is no longer "
                           "in the store; start a new session", "not_found") from None
        key = (session_id, data["path_version"])
        with self._paths_lock:
            path = self._paths.get(key)
        if path is None:
            blob = self.backend.load_path(session_id)
            if blob is None:
                raise missing
            path = unpack_path(blob)
            self._remember_path(key, path)
        history = deque((tuple(row) for row in data["history"]), maxlen=limits.MAX_HISTORY)
        obstacles = np.asarray(data["obstacles"], dtype=float).reshape(-1, 5)
        last = data["last_position"]
        session = Session(
            id=session_id, map_id=data["map_id"], grid=grid, planner=planner,
            goal=np.asarray(data["goal"], dtype=float), vertices=path[0], path=path[1],
            corridor=data["corridor"], history=history, obstacles=obstacles,
            last_position=None if last is None else np.asarray(last, dtype=float),
            steps=data["steps"], replans=data["replans"], fallbacks=data["fallbacks"],
            distance=data["distance"], step_seconds=data["step_seconds"],
            client=data["client"], planner_spec=spec, params=data["params"], version=version,
            path_version=data["path_version"], created=data["created"],
            touched=data["touched"], robot=data.get("robot"))
        session.controller.restore(data.get("term_state") or {})
        return session

    def commit(self, session: Session, *, path_changed: bool = False) -> None:
        session.touched = time.time()
        if path_changed:
            session.path_version += 1
        blob = pack_path(session.vertices, session.path) if path_changed else None
        saved = self.backend.save(session.id, session.version,
                                  json.dumps(record(session)).encode(), blob, session.touched)
        if not saved:
            raise ApiError(409, ["path", "session_id"],
                           "the session changed while this step ran (another step or goal of "
                           "it, on another connection); send one request of a session at a "
                           "time", "session_conflict")
        session.version += 1
        if path_changed:
            self._remember_path((session.id, session.path_version),
                                (session.vertices, session.path))

    def delete(self, session_id: str) -> None:
        self.get(session_id, touch=False)
        self.backend.delete(session_id)


# ------------------------------------------------------------------ backends
_SAVE = """
if redis.call('HGET', KEYS[1], 'v') ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'v', ARGV[2], 'rec', ARGV[3])
if ARGV[4] ~= '' then redis.call('HSET', KEYS[1], 'path', ARGV[4]) end
redis.call('ZADD', KEYS[2], ARGV[5], ARGV[6])
return 1
"""


class RedisSessions:
    """Sessions in the Redis of a :class:`~app.api.store.RedisStore` (its connection)."""

    def __init__(self, store: Any) -> None:
        self._redis = store._redis
        self._prefix = store._prefix + "session:"
        self._ids = store._prefix + "sessions"
        self._save = self._redis.register_script(_SAVE)
        self.url = store.url

    def _guard(self, fn: Any, *args: Any) -> Any:
        from .store import _guarded

        return _guarded(fn, self.url)(*args)

    def create(self, session_id: str, rec: bytes, path: bytes, client: str, now: float) -> None:
        def run() -> None:
            pipe = self._redis.pipeline()
            pipe.hset(self._prefix + session_id,
                      mapping={"v": 0, "rec": rec, "path": path, "client": client})
            pipe.zadd(self._ids, {session_id: now})
            pipe.execute()
        self._guard(run)

    def load(self, session_id: str) -> tuple[int, bytes] | None:
        version, rec = self._guard(self._redis.hmget, self._prefix + session_id, ["v", "rec"])
        return None if version is None or rec is None else (int(version), rec)

    def load_path(self, session_id: str) -> bytes | None:
        return self._guard(self._redis.hget, self._prefix + session_id, "path")

    def save(self, session_id: str, version: int, rec: bytes, path: bytes | None,
             now: float) -> bool:
        return bool(self._guard(self._save, [self._prefix + session_id, self._ids],
                                [version, version + 1, rec, path or b"", now, session_id]))

    def delete(self, session_id: str) -> None:
        def run() -> None:
            pipe = self._redis.pipeline()
            pipe.delete(self._prefix + session_id)
            pipe.zrem(self._ids, session_id)
            pipe.execute()
        self._guard(run)

    def expire(self, cutoff: float) -> None:
        for raw in self._guard(self._redis.zrangebyscore, self._ids, "-inf", cutoff):
            self.delete(raw.decode())

    def count(self) -> int:
        return int(self._guard(self._redis.zcard, self._ids))

    def count_client(self, client: str) -> int:
        def run() -> int:
            ids = self._redis.zrange(self._ids, 0, -1)
            pipe = self._redis.pipeline()
            for raw in ids:
                pipe.hget(self._prefix + raw.decode(), "client")
            return sum(1 for value in pipe.execute() if value is not None
                       and value.decode() == client)
        return self._guard(run)


class FolderSessions:
    """Sessions as files in a folder (``<data dir>/maps/sessions``), for every process on
    the machine: ``<id>.json`` is read under a shared ``flock`` of itself and
    compare-and-set in place under an exclusive one (no temporary file per step);
    ``<id>.path`` is replaced atomically when the path changes."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    @staticmethod
    @contextlib.contextmanager
    def _flocked(handle: Any, exclusive: bool) -> Any:
        try:
            import fcntl
        except ImportError:  # no flock (Windows): unguarded between processes
            yield
            return
        fcntl.flock(handle, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)

    def _file(self, session_id: str, suffix: str) -> Path:
        if _SESSION_ID.fullmatch(session_id) is None:
            raise FileNotFoundError(session_id)
        return self.root / (session_id + suffix)

    def _write(self, path: Path, data: bytes) -> None:
        handle, temporary = tempfile.mkstemp(dir=self.root, prefix=".tmp-")
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(data)
            os.replace(temporary, path)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise

    def _read(self, session_id: str) -> dict | None:
        try:
            with open(self._file(session_id, ".json"), "rb") as handle, \
                    self._flocked(handle, False):
                data = handle.read()
        except FileNotFoundError:
            return None
        return json.loads(data) if data else None

    def create(self, session_id: str, rec: bytes, path: bytes, client: str, now: float) -> None:
        self._write(self._file(session_id, ".path"), path)
        self._write(self._file(session_id, ".json"), json.dumps(
            {"v": 0, "client": client, "touched": now, "rec": rec.decode()}).encode())

    def load(self, session_id: str) -> tuple[int, bytes] | None:
        entry = self._read(session_id)
        return None if entry is None else (entry["v"], entry["rec"].encode())

    def load_path(self, session_id: str) -> bytes | None:
        try:
            return self._file(session_id, ".path").read_bytes()
        except FileNotFoundError:
            return None

    def save(self, session_id: str, version: int, rec: bytes, path: bytes | None,
             now: float) -> bool:
        try:
            handle = open(self._file(session_id, ".json"), "r+b")
        except FileNotFoundError:
            return False
        with handle, self._flocked(handle, True):
            data = handle.read()
            entry = json.loads(data) if data else None
            if entry is None or entry["v"] != version:
                return False
            if path is not None:
                self._write(self._file(session_id, ".path"), path)
            entry.update(v=version + 1, touched=now, rec=rec.decode())
            handle.seek(0)
            handle.write(json.dumps(entry).encode())
            handle.truncate()
            return True

    def delete(self, session_id: str) -> None:
        for suffix in (".json", ".path"):
            self._file(session_id, suffix).unlink(missing_ok=True)

    def _entries(self) -> list[tuple[str, dict]]:
        out = []
        for path in self.root.glob("*.json"):
            entry = self._read(path.stem) if _SESSION_ID.fullmatch(path.stem) else None
            if entry is not None:
                out.append((path.stem, entry))
        return out

    def expire(self, cutoff: float) -> None:
        for session_id, entry in self._entries():
            if entry["touched"] < cutoff:
                self.delete(session_id)

    def count(self) -> int:
        return len(self._entries())

    def count_client(self, client: str) -> int:
        return sum(1 for _, entry in self._entries() if entry["client"] == client)
