"""Where posted maps live: one store every worker reads, bounded by bytes.

A map is kept as two byte strings under its content id (``sha256-<16 hex>``,
:func:`~app.api.state.content_id`): ``meta``, UTF-8 JSON of everything but the cells
(name, shape, resolution, origin, bounds, start, goal, moving obstacles), and ``cells``,
the occupancy as int8, row-major. Nothing is pickled. The same content always gets the
same id, so concurrent writers of one map write the same bytes.

Backends, one interface (:class:`MapStore`):

* :class:`MemoryStore`: a dict in this process (the library default).
* :class:`DirectoryStore`: ``<dir>/<id>.meta.json`` and ``<dir>/<id>.cells``, written
  atomically (temporary file, then ``os.replace``), shared by every process on the
  machine (``mcdwa api --data-dir``; the CLI's default is the user's cache folder).
* :class:`RedisStore`: a Redis server (``mcdwa api --store redis://host:6379/0``),
  shared by several machines; redis-py.

Each is bounded by ``max_bytes`` (``cost(meta, cells)`` summed: the bytes, or for the
folder their disk use); beyond it the least recently used maps are dropped (at least one
map is always kept).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from mcdwa.maps.grid import GridMap
from mcdwa.maps.obstacles import MovingObstacle

from .limits import MAX_STORE_BYTES

DEFAULT_MAX_BYTES = MAX_STORE_BYTES
STORE_ID = re.compile(r"sha256-[0-9a-f]{16}")  # the only ids a store holds (content ids)


def is_store_id(map_id: object) -> bool:
    return isinstance(map_id, str) and STORE_ID.fullmatch(map_id) is not None


# ---------------------------------------------------------------- encoding
def map_meta(grid: GridMap) -> dict[str, Any]:
    """The JSON-able description of ``grid`` without its cells (also what ``GET /maps`` lists)."""
    return {"name": grid.name, "description": grid.description, "shape": list(grid.shape),
            "resolution": float(grid.resolution), "origin": [float(v) for v in grid.origin],
            "bounds": [float(v) for v in grid.bounds],
            "start": None if grid.start is None else [float(v) for v in grid.start],
            "goal": None if grid.goal is None else [float(v) for v in grid.goal],
            "moving_obstacles": [o.to_dict() for o in grid.moving_obstacles]}


def encode_map(grid: GridMap) -> tuple[bytes, bytes]:
    """(meta JSON bytes, int8 cells) of ``grid``."""
    meta = json.dumps(map_meta(grid), separators=(",", ":")).encode()
    return meta, np.ascontiguousarray(grid.occupancy, dtype=np.int8).tobytes()


def decode_map(meta: bytes, cells: bytes) -> GridMap:
    """The GridMap of :func:`encode_map`'s bytes."""
    info = json.loads(meta)
    occupancy = np.frombuffer(cells, dtype=np.int8).reshape(info["shape"]).astype(np.int16)
    obstacles = tuple(MovingObstacle(tuple(o["start"]), tuple(o["end"]), o["speed"],
                                     o["radius"], o["phase"]) for o in info["moving_obstacles"])
    return GridMap(occupancy=occupancy, resolution=info["resolution"],
                   origin=tuple(info["origin"]), name=info["name"],
                   description=info["description"],
                   start=None if info["start"] is None else tuple(info["start"]),
                   goal=None if info["goal"] is None else tuple(info["goal"]),
                   moving_obstacles=obstacles)


# ---------------------------------------------------------------- backends
class MapStore:
    """The interface: content id -> (meta, cells), least recently used dropped past
    ``max_bytes``. Implementations are safe to share between threads."""

    max_bytes: int

    def put(self, map_id: str, meta: bytes, cells: bytes) -> bool:
        """Store the map (idempotent); True if it was not there. Marks it recently used."""
        raise NotImplementedError

    def get(self, map_id: str) -> tuple[bytes, bytes] | None:
        """(meta, cells), marking it recently used; None if absent."""
        raise NotImplementedError

    def meta(self, map_id: str) -> bytes | None:
        """The meta JSON alone (listing); None if absent."""
        raise NotImplementedError

    def touch(self, map_id: str) -> bool:
        """Mark recently used; False if absent."""
        raise NotImplementedError

    def ids_after(self, cursor: str, limit: int) -> list[str]:
        """Up to ``limit`` ids greater than ``cursor`` (``""``: from the first), sorted."""
        raise NotImplementedError

    def count(self) -> int:
        raise NotImplementedError

    def cost(self, meta: bytes, cells: bytes) -> int:
        """What one map counts toward ``max_bytes``."""
        return len(meta) + len(cells)

    def size_bytes(self) -> int:
        raise NotImplementedError


class StoreUnavailable(Exception):
    """The shared store cannot be reached (Redis down, timing out): a 503, not a 500.

    ``component`` names what is down (``"store"``), ``str()`` says which store and why.
    """

    component = "store"


def _check_max_bytes(max_bytes: int) -> int:
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1:
        raise ValueError(f"store max_bytes = {max_bytes!r} must be a positive integer of bytes")
    return max_bytes


class MemoryStore(MapStore):
    """In this process only (tests, single-worker use)."""

    def __init__(self, *, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.max_bytes = _check_max_bytes(max_bytes)
        self._maps: OrderedDict[str, tuple[bytes, bytes]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def put(self, map_id: str, meta: bytes, cells: bytes) -> bool:
        with self._lock:
            if map_id in self._maps:
                self._maps.move_to_end(map_id)
                return False
            self._maps[map_id] = (meta, cells)
            self._bytes += len(meta) + len(cells)
            while self._bytes > self.max_bytes and len(self._maps) > 1:
                _, (old_meta, old_cells) = self._maps.popitem(last=False)
                self._bytes -= len(old_meta) + len(old_cells)
            return True

    def get(self, map_id: str) -> tuple[bytes, bytes] | None:
        with self._lock:
            if map_id not in self._maps:
                return None
            self._maps.move_to_end(map_id)
            return self._maps[map_id]

    def meta(self, map_id: str) -> bytes | None:
        with self._lock:
            entry = self._maps.get(map_id)
            return None if entry is None else entry[0]

    def touch(self, map_id: str) -> bool:
        return self.get(map_id) is not None

    def ids_after(self, cursor: str, limit: int) -> list[str]:
        with self._lock:
            return sorted(k for k in self._maps if k > cursor)[:limit]

    def count(self) -> int:
        return len(self._maps)

    def size_bytes(self) -> int:
        return self._bytes


class DirectoryStore(MapStore):
    """Files in one folder, shared by every process that opens the same folder.

    ``<id>.meta.json`` and ``<id>.cells`` per map, and an index, ``index.sqlite3`` (SQLite,
    WAL), of every map's disk use and last use. Disk use is each file's size rounded up to
    the file system's block size, which is what a file takes (a 300-byte file takes a
    4 KiB block: counting bytes under-counted 8,000 tiny maps 47-fold). Putting, counting,
    listing and evicting read the index, never the folder; SQLite's locking keeps the
    index consistent between processes. An index missing at start is rebuilt from the
    files once. Recency is written at most once a second per map and process.

    Parameters
    ----------
    root : path
        Created if missing.
    max_bytes : int
        Disk use kept (files' allocated size).
    """

    _META, _CELLS, _INDEX = ".meta.json", ".cells", "index.sqlite3"
    TOUCH_INTERVAL_S = 1.0

    def __init__(self, root: str | Path, *, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.max_bytes = _check_max_bytes(max_bytes)
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            self._block = max(int(os.statvfs(self.root).f_frsize), 1)
        except (AttributeError, OSError):  # no statvfs (Windows)
            self._block = 4096
        self._local = threading.local()
        self._touched: dict[str, float] = {}
        new = not (self.root / self._INDEX).exists()
        with self._transaction() as db:
            db.execute("CREATE TABLE IF NOT EXISTS maps (id TEXT PRIMARY KEY, "
                       "bytes INTEGER NOT NULL, used REAL NOT NULL)")
            db.execute("CREATE INDEX IF NOT EXISTS maps_by_use ON maps (used)")
            if new:
                db.executemany("INSERT OR IGNORE INTO maps VALUES (?, ?, ?)", self._scan())

    # ------------------------------------------------------------ the index
    def _db(self) -> Any:
        db = getattr(self._local, "db", None)
        if db is None:
            import sqlite3

            db = sqlite3.connect(self.root / self._INDEX, timeout=30.0, isolation_level=None,
                                 check_same_thread=False)
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
            self._local.db = db
        return db

    @contextlib.contextmanager
    def _transaction(self) -> Any:
        db = self._db()
        db.execute("BEGIN IMMEDIATE")
        try:
            yield db
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")

    def _scan(self) -> list[tuple[str, int, float]]:
        """(id, disk bytes, mtime) of the maps in the folder (a missing index, once)."""
        rows = []
        for meta in self.root.glob("sha256-*" + self._META):
            map_id = meta.name[:-len(self._META)]
            try:
                stat, cells = meta.stat(), self._path(map_id, self._CELLS).stat()
            except (FileNotFoundError, ValueError):
                continue
            rows.append((map_id, self._on_disk(stat.st_size) + self._on_disk(cells.st_size),
                         stat.st_mtime))
        return rows

    def _on_disk(self, size: int) -> int:
        return -(-size // self._block) * self._block

    def cost(self, meta: bytes, cells: bytes) -> int:
        """Disk bytes a map with these two files takes (what ``max_bytes`` counts)."""
        return self._on_disk(len(meta)) + self._on_disk(len(cells))

    def _path(self, map_id: str, suffix: str) -> Path:
        if not is_store_id(map_id):  # never a path a client chose
            raise FileNotFoundError(f"{map_id!r} is not a content id")
        return self.root / (map_id + suffix)

    def _write(self, path: Path, data: bytes) -> None:
        handle, temporary = tempfile.mkstemp(dir=self.root, prefix=".tmp-")
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(data)
            os.replace(temporary, path)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise

    # ------------------------------------------------------------ the interface
    def put(self, map_id: str, meta: bytes, cells: bytes) -> bool:
        if not is_store_id(map_id):
            raise ValueError(f"{map_id!r} is not a content id")
        if self._mark_used(map_id):
            return False
        self._write(self._path(map_id, self._CELLS), cells)
        self._write(self._path(map_id, self._META), meta)
        victims = []
        with self._transaction() as db:
            added = db.execute("INSERT OR IGNORE INTO maps VALUES (?, ?, ?)",
                               (map_id, self.cost(meta, cells), time.time())).rowcount
            total = db.execute("SELECT COALESCE(SUM(bytes), 0) FROM maps").fetchone()[0]
            while total > self.max_bytes:
                oldest = db.execute("SELECT id, bytes FROM maps WHERE id != ? ORDER BY used "
                                    "LIMIT 64", (map_id,)).fetchall()
                if not oldest:
                    break
                for victim, size in oldest:
                    if total <= self.max_bytes:
                        break
                    db.execute("DELETE FROM maps WHERE id = ?", (victim,))
                    victims.append(victim)
                    total -= size
        for victim in victims:  # after the commit: no process finds them in the index now
            self._touched.pop(victim, None)
            self._path(victim, self._META).unlink(missing_ok=True)
            self._path(victim, self._CELLS).unlink(missing_ok=True)
        return bool(added)

    def _mark_used(self, map_id: str) -> bool:
        """Set the map's last use to now; False if the index does not hold it."""
        with self._transaction() as db:
            found = db.execute("UPDATE maps SET used = ? WHERE id = ?",
                               (time.time(), map_id)).rowcount > 0
        if found:
            self._touched[map_id] = time.monotonic()
        return found

    def get(self, map_id: str) -> tuple[bytes, bytes] | None:
        if not is_store_id(map_id) or not self._mark_used(map_id):
            return None
        try:
            meta = self._path(map_id, self._META).read_bytes()
            cells = self._path(map_id, self._CELLS).read_bytes()
        except FileNotFoundError:  # deleted behind the index's back
            with self._transaction() as db:
                db.execute("DELETE FROM maps WHERE id = ?", (map_id,))
            return None
        return meta, cells

    def meta(self, map_id: str) -> bytes | None:
        try:
            return self._path(map_id, self._META).read_bytes()
        except FileNotFoundError:
            return None

    def touch(self, map_id: str) -> bool:
        last = self._touched.get(map_id)
        if last is not None and time.monotonic() - last < self.TOUCH_INTERVAL_S:
            return self._path(map_id, self._META).exists()
        return is_store_id(map_id) and self._mark_used(map_id)

    def ids_after(self, cursor: str, limit: int) -> list[str]:
        rows = self._db().execute("SELECT id FROM maps WHERE id > ? ORDER BY id LIMIT ?",
                                  (cursor, int(limit))).fetchall()
        return [row[0] for row in rows]

    def count(self) -> int:
        return int(self._db().execute("SELECT COUNT(*) FROM maps").fetchone()[0])

    def size_bytes(self) -> int:
        return int(self._db().execute("SELECT COALESCE(SUM(bytes), 0) FROM maps").fetchone()[0])


class RedisStore(MapStore):
    """A Redis server (redis-py), shared by every process and machine that uses it.

    Keys (``prefix`` default ``mcdwa:``): ``<prefix>map:<id>`` a hash (meta, cells,
    size); ``<prefix>lru`` a sorted set by last use; ``<prefix>ids`` a sorted set for
    listing in id order; ``<prefix>bytes`` the total size.

    Parameters
    ----------
    url : str
        ``redis://host:port/db``.
    max_bytes : int
    """

    def __init__(self, url: str, *, max_bytes: int = DEFAULT_MAX_BYTES,
                 prefix: str = "mcdwa:") -> None:
        import redis

        self.max_bytes = _check_max_bytes(max_bytes)
        self.url = url
        # bounded waits: a Redis that hangs gives 503s, not requests that never answer
        self._redis = redis.Redis.from_url(url, socket_timeout=5.0, socket_connect_timeout=2.0)
        self._prefix = prefix
        self._redis.ping()  # fail at start-up, naming the URL, not at the first request

    def __getattribute__(self, name: str) -> Any:
        attribute = object.__getattribute__(self, name)
        if name.startswith("_") or name not in _REDIS_CALLS:
            return attribute
        return _guarded(attribute, object.__getattribute__(self, "url"))

    def _key(self, map_id: str) -> str:
        return f"{self._prefix}map:{map_id}"

    def put(self, map_id: str, meta: bytes, cells: bytes) -> bool:
        key, size = self._key(map_id), len(meta) + len(cells)
        if not self._redis.hsetnx(key, "size", size):  # another writer got there first
            self.touch(map_id)
            return False
        pipe = self._redis.pipeline()
        pipe.hset(key, mapping={"meta": meta, "cells": cells})
        pipe.zadd(self._prefix + "ids", {map_id: 0})
        pipe.zadd(self._prefix + "lru", {map_id: time.time()})
        pipe.incrby(self._prefix + "bytes", size)
        pipe.execute()
        self._evict(keep=map_id)
        return True

    def _evict(self, *, keep: str) -> None:
        while int(self._redis.get(self._prefix + "bytes") or 0) > self.max_bytes:
            oldest = self._redis.zrange(self._prefix + "lru", 0, 1)
            victims = [v.decode() for v in oldest if v.decode() != keep]
            if not victims:
                return
            victim = victims[0]
            if not self._redis.zrem(self._prefix + "lru", victim):
                continue  # another process evicted it
            size = int(self._redis.hget(self._key(victim), "size") or 0)
            pipe = self._redis.pipeline()
            pipe.delete(self._key(victim))
            pipe.zrem(self._prefix + "ids", victim)
            pipe.decrby(self._prefix + "bytes", size)
            pipe.execute()

    def get(self, map_id: str) -> tuple[bytes, bytes] | None:
        meta, cells = self._redis.hmget(self._key(map_id), ["meta", "cells"])
        if meta is None or cells is None:
            return None
        self.touch(map_id)
        return meta, cells

    def meta(self, map_id: str) -> bytes | None:
        return self._redis.hget(self._key(map_id), "meta")

    def touch(self, map_id: str) -> bool:
        return bool(self._redis.zadd(self._prefix + "lru", {map_id: time.time()}, xx=True,
                                     ch=True)) or bool(self._redis.exists(self._key(map_id)))

    def ids_after(self, cursor: str, limit: int) -> list[str]:
        low = f"({cursor}" if cursor else "-"
        return [v.decode() for v in self._redis.zrangebylex(self._prefix + "ids", low, "+",
                                                            start=0, num=limit)]

    def count(self) -> int:
        return int(self._redis.zcard(self._prefix + "ids"))

    def size_bytes(self) -> int:
        return int(self._redis.get(self._prefix + "bytes") or 0)


_REDIS_CALLS = frozenset({"put", "get", "meta", "touch", "ids_after", "count", "size_bytes"})


def _guarded(method: Any, url: str) -> Any:
    """``method`` with redis-py's connection and timeout errors as :class:`StoreUnavailable`."""
    import redis

    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return method(*args, **kwargs)
        except (redis.exceptions.ConnectionError, redis.exceptions.TimeoutError,
                redis.exceptions.BusyLoadingError) as exc:
            shown = re.sub(r"//[^@/]*@", "//", url)  # no password in an answer
            raise StoreUnavailable(f"the map store {shown} cannot be reached "
                                   f"({type(exc).__name__})") from exc

    return call


def open_store(spec: str | None = None, *, data_dir: str | Path | None = None,
               max_bytes: int = DEFAULT_MAX_BYTES) -> MapStore:
    """The store a command line names: ``redis://...`` / ``rediss://...``, ``memory``, or
    (None) a :class:`DirectoryStore` in ``data_dir`` (default: the user's cache folder,
    ``platformdirs.user_cache_dir("mcdwa")``, subfolder ``maps``)."""
    if spec is not None and spec.startswith(("redis://", "rediss://", "unix://")):
        return RedisStore(spec, max_bytes=max_bytes)
    if spec == "memory":
        return MemoryStore(max_bytes=max_bytes)
    if spec is not None:
        raise ValueError(f"store {spec!r}: expected redis://host:port/db or memory "
                         "(the default is a folder: --data-dir)")
    if data_dir is None:
        import platformdirs

        data_dir = platformdirs.user_cache_dir("mcdwa")
    return DirectoryStore(Path(data_dir) / "maps", max_bytes=max_bytes)
