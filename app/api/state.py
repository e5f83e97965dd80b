"""The map registry: bundled maps by name, inline maps by a content-derived id.

Map ids are dictionary keys, never file paths: bundled maps are found once by
listing ``maps_dir`` and are then looked up by name only.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from mcdwa.maps.bundled import maps_in
from mcdwa.maps.formats import load_map
from mcdwa.maps.grid import GridMap

from .limits import MAX_INLINE_CELLS_TOTAL


class UnknownMapError(KeyError):
    """No map with this id is registered; ``str()`` lists what is known."""

    def __init__(self, map_id: str, known: list[str]) -> None:
        shown = ", ".join(known[:20]) + (", ..." if len(known) > 20 else "")
        super().__init__(f"unknown map id {map_id!r}; known: {shown or '(none)'}")
        self.map_id = map_id

    def __str__(self) -> str:
        return str(self.args[0])


def content_id(grid: GridMap) -> str:
    """``sha256-<16 hex>`` of the occupancy, shape, resolution, origin, start, goal, obstacles.

    Two maps with the same content get the same id; name and description are
    labels and do not count.
    """
    digest = hashlib.sha256()
    digest.update(np.asarray(grid.shape, dtype="<i8").tobytes())
    digest.update(np.ascontiguousarray(grid.occupancy, dtype=np.int8).tobytes())
    digest.update(np.asarray([grid.resolution, *grid.origin], dtype="<f8").tobytes())
    def floats(values) -> list[float] | None:
        return None if values is None else [float(v) for v in values]

    obstacles = [[*map(float, (*o.start, *o.end, o.speed, o.radius, o.phase))]
                 for o in grid.moving_obstacles]
    extras = repr((floats(grid.start), floats(grid.goal), obstacles))
    digest.update(extras.encode())
    return "sha256-" + digest.hexdigest()[:16]


class MapRegistry:
    """Thread-safe map id -> GridMap.

    Bundled maps (``<maps_dir>/*.yaml``) are registered by file stem and
    loaded on first use. Maps added with ``evictable=True`` (``POST /maps``)
    share a cell budget and the least recently used ones are dropped beyond it.

    Parameters
    ----------
    maps_dir : path or None
        Folder of Nav2 map YAML files; None registers no bundled maps.
    inline_cells_budget : int
        Total cells of evictable maps kept at once.
    """

    def __init__(self, maps_dir: str | Path | None = None, *,
                 inline_cells_budget: int = MAX_INLINE_CELLS_TOTAL) -> None:
        self._lock = threading.RLock()
        self._files: dict[str, Path] = {}
        if maps_dir is not None and Path(maps_dir).is_dir():
            self._files = maps_in(maps_dir)
        self._loaded: dict[str, GridMap] = {}
        self._evictable: OrderedDict[str, int] = OrderedDict()
        self._budget = int(inline_cells_budget)

    def ids(self) -> list[str]:
        """Every registered id: bundled names (sorted), then added maps in insertion order."""
        with self._lock:
            added = [key for key in self._loaded if key not in self._files]
            return [*self._files, *added]

    def __contains__(self, map_id: object) -> bool:
        with self._lock:
            return map_id in self._files or map_id in self._loaded

    def is_bundled(self, map_id: str) -> bool:
        return map_id in self._files

    def get(self, map_id: str) -> GridMap:
        """The map registered as ``map_id``; :class:`UnknownMapError` if there is none."""
        with self._lock:
            grid = self._loaded.get(map_id)
            if grid is not None:
                if map_id in self._evictable:
                    self._evictable.move_to_end(map_id)
                return grid
            if map_id not in self._files:
                raise UnknownMapError(map_id, self.ids())
            grid = load_map(self._files[map_id])
            self._loaded[map_id] = grid
            return grid

    def add(self, grid: GridMap, *, evictable: bool = False) -> str:
        """Register ``grid`` under its content id and return the id (idempotent).

        ``evictable=False`` (in-process callers such as the viewer) keeps the
        map for the life of the app.
        """
        if not isinstance(grid, GridMap):
            raise TypeError(f"grid must be a GridMap, got {type(grid).__name__}")
        map_id = content_id(grid)
        with self._lock:
            if map_id in self._loaded:
                if not evictable:
                    self._evictable.pop(map_id, None)
                elif map_id in self._evictable:
                    self._evictable.move_to_end(map_id)
                return map_id
            self._loaded[map_id] = grid
            if evictable:
                self._evictable[map_id] = int(grid.occupancy.size)
                self._evict()
        return map_id

    def _evict(self) -> None:
        while len(self._evictable) > 1 and sum(self._evictable.values()) > self._budget:
            oldest, _ = self._evictable.popitem(last=False)
            self._loaded.pop(oldest, None)
