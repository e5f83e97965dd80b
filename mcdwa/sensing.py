"""Sensing: a laser that sees obstacles within range, and the costmap built from it.

With sensing on, the planners do not read the true map. A planar laser on the robot
(:class:`SensingConfig`: BARN's Jackal, a Hokuyo UST-10 of 720 beams over 270°) casts its
beams over the true grid each costmap update (:func:`mcdwa.backend.numpy_impl.raycast`),
and :class:`SensedCostmap` keeps what it saw, as costmap_2d's ObstacleLayer does:

- **clearing** (``raytraceFreespace``): every cell a beam passes through, up to its hit or
  ``raytrace_range``, the end cell included, becomes free;
- **marking**, after the clearing: the cell each beam hits is an obstacle when the hit is
  nearer than ``obstacle_range`` (a hit between ``obstacle_range`` and ``raytrace_range``
  clears its own cell and does not mark it, as costmap_2d's order of the two does);
- **unknown space**: a cell no beam reached is free for the planners when
  ``track_unknown_space`` is false (costmap_2d's default, which BARN keeps), blocked
  otherwise.

:meth:`SensedCostmap.world` is a :class:`mcdwa.world.World` over the sensed grid (a
:class:`mcdwa.maps.grid.GridMap` whose blocked cells are the marks): the local planner,
its inflation cost (the ``obstacle_cost`` term's ``inflation_radius`` and
``cost_scaling_factor``), the navigator's re-planning and its checks all read it, while the
simulator keeps checking contacts on the true map. Moving discs stop the beams too; a disc
that some beam hits within ``obstacle_range`` is passed to the planner (with its velocity,
as a tracker would), the others are not; discs are not marked in the grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa import backend
from mcdwa.backend import ClearanceTable
from mcdwa.dwa.params import ParameterError
from mcdwa.maps.grid import GridMap
from mcdwa.world import World

# planner preset -> its sensing when a run names none (the BARN anchor senses, as BARN does)
PLANNER_SENSING: Mapping[str, bool] = MappingProxyType({"move-base-dwa": True})
SWITCH_WORDS = {"on": True, "off": False, "true": True, "false": False}

# field -> (min, max, unit); ranges are closed
_LIMITS: Mapping[str, tuple[float, float, str]] = MappingProxyType({
    "obstacle_range": (0.01, 100.0, "m"),
    "raytrace_range": (0.01, 100.0, "m"),
    "field_of_view": (1e-3, 2 * math.pi, "rad"),
    "beams": (1, 100_000, "beams"),
    "update_frequency": (0.0, 1000.0, "Hz"),
})


@dataclass(frozen=True)
class SensingConfig:
    """The laser and the obstacle layer.

    Attributes
    ----------
    enabled : bool
        False: the planners read the true map (Table II's setting).
    obstacle_range : float
        m; hits nearer than this mark their cell (BARN's costmap_common_params: 2.5).
    raytrace_range : float
        m; beams clear the cells they pass through up to this (BARN: 3.0).
    field_of_view : float
        rad, centred on the robot's heading (BARN's Jackal laser, the UST-10 of
        jackal_description's ``hokuyo_ust10`` macro: -2.35619 .. 2.35619, 270°).
    beams : int
        Beams spread evenly over the field of view, both ends included (the UST-10 macro's
        ``sample_size``: 720).
    update_frequency : float
        Hz; costmap updates (BARN's local costmap: 20). 0: every control cycle.
    track_unknown_space : bool
        True: cells no beam reached are blocked for the planners (costmap_2d's
        NO_INFORMATION); False (costmap_2d's default, BARN's): free.
    """

    enabled: bool = False
    obstacle_range: float = 2.5
    raytrace_range: float = 3.0
    field_of_view: float = 2 * 2.35619
    beams: int = 720
    update_frequency: float = 20.0
    track_unknown_space: bool = False

    def __post_init__(self) -> None:
        for name, (low, high, unit) in _LIMITS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)):
                raise ParameterError(f"sensing.{name} = {value!r}: expected a number in "
                                     f"[{low:g}, {high:g}] {unit}")
            if not (math.isfinite(value) and low <= value <= high):
                raise ParameterError(f"sensing.{name} = {value!r} {unit} is outside "
                                     f"[{low:g}, {high:g}]")
        if int(self.beams) != self.beams:
            raise ParameterError(f"sensing.beams = {self.beams!r}: expected an integer in "
                                 "[1, 100000]")
        object.__setattr__(self, "beams", int(self.beams))
        for name in ("enabled", "track_unknown_space"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"sensing.{name} = {getattr(self, name)!r}: expected "
                                     "true or false")

    @property
    def name(self) -> str:
        """``on`` or ``off`` (the bench's column)."""
        return "on" if self.enabled else "off"

    def beam_offsets(self) -> np.ndarray:
        """Each beam's angle from the heading, rad, ndarray of shape (beams,)."""
        half = 0.5 * self.field_of_view
        if self.beams == 1:
            return np.zeros(1)
        return np.linspace(-half, half, self.beams)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


SENSING_KEYS = tuple(f.name for f in fields(SensingConfig))


def get_sensing(spec: Any = None, *, planner: str | None = None) -> SensingConfig:
    """A :class:`SensingConfig` from a switch, a mapping or a config.

    Parameters
    ----------
    spec : None, bool, "on" / "off", mapping of :class:`SensingConfig` fields, or
        SensingConfig
        None: the planner preset's own (:data:`PLANNER_SENSING`, on for ``move-base-dwa``),
        else off. A mapping without ``enabled`` means on.
    planner : str, optional
        The preset name, for the default.

    Raises
    ------
    ParameterError
        An unknown word or key, or a value outside its range (the message names it).
    """
    if spec is None:
        return SensingConfig(enabled=PLANNER_SENSING.get(planner or "", False))
    if isinstance(spec, SensingConfig):
        return spec
    if isinstance(spec, bool):
        return SensingConfig(enabled=spec)
    if isinstance(spec, str):
        word = spec.strip().lower()
        if word not in SWITCH_WORDS:
            raise ParameterError(f"sensing = {spec!r}: expected on or off")
        return SensingConfig(enabled=SWITCH_WORDS[word])
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - set(SENSING_KEYS))
        if unknown:
            raise ParameterError(f"sensing: unknown key {unknown[0]!r}; keys: "
                                 f"{', '.join(SENSING_KEYS)}")
        return SensingConfig(**{"enabled": True, **dict(spec)})
    raise ParameterError(f"sensing = {spec!r}: expected on, off, a mapping or a SensingConfig")


def _disc_ranges(x: float, y: float, cos: np.ndarray, sin: np.ndarray,
                 discs: np.ndarray) -> np.ndarray:
    """Distance along each beam to each disc's edge, inf where it misses, (B, J), m.

    The ray p + t u meets the circle |p + t u - c| = r at t = b - sqrt(b² - (|p-c|² - r²)),
    b = u · (c - p); a sensor inside a disc sees it at 0.
    """
    if len(discs) == 0:
        return np.full((len(cos), 0), np.inf)
    dx, dy = discs[:, 0] - x, discs[:, 1] - y  # (J,)
    along = cos[:, None] * dx[None] + sin[:, None] * dy[None]  # (B, J)
    inside = dx * dx + dy * dy - discs[:, 4] ** 2  # (J,), <= 0: the sensor is in the disc
    discriminant = along * along - inside[None]
    with np.errstate(invalid="ignore"):
        t = along - np.sqrt(discriminant)
    t = np.where((discriminant >= 0) & (t >= 0), t, np.inf)
    return np.where(inside[None] <= 0, 0.0, t)


class SensedCostmap:
    """What the robot has seen of a true map: marks, clears and the world built on them.

    Parameters
    ----------
    truth : GridMap
        The true map (the beams are cast over its cells; the sensed grid has its geometry).
    config : SensingConfig

    Attributes
    ----------
    marked : ndarray of shape (H, W), bool, the obstacle cells
    seen : ndarray of shape (H, W), bool, cells some beam reached (marked or cleared)
    version : int, bumped whenever ``marked`` (or, tracking unknown space, ``seen``) changes
    updates : int, scans taken
    last_scan : tuple or None, the last scan's (x, y, angles (B,), ranges (B,)) for drawing
    """

    def __init__(self, truth: GridMap, config: SensingConfig) -> None:
        self.truth, self.config = truth, config
        self.marked = np.zeros(truth.shape, dtype=bool)
        self.seen = np.zeros(truth.shape, dtype=bool)
        self.version = 0
        self.updates = 0
        self.last_scan: tuple | None = None
        self._last_time: float | None = None
        self._grid: tuple[int, GridMap] | None = None
        self._visible = np.zeros(0, dtype=bool)

    def due(self, time: float) -> bool:
        """Whether a scan is due at ``time`` s (``update_frequency``; 0: always)."""
        f = self.config.update_frequency
        return self._last_time is None or f == 0 or time - self._last_time >= 1 / f - 1e-9

    def update(self, pose: np.ndarray, discs: np.ndarray | None = None, *,
               time: float = 0.0) -> bool:
        """One scan from ``pose`` ([x, y, yaw, ...]): clear, then mark. True if it changed
        the grid.

        Parameters
        ----------
        pose : ndarray of shape (>=3,)
        discs : ndarray of shape (J, 5), optional
            The true moving discs now, [x, y, vx, vy, radius]: they stop the beams.
        time : float, s (for :meth:`due`)
        """
        c = self.config
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        angles = yaw + c.beam_offsets()
        cos, sin = np.cos(angles), np.sin(angles)
        discs = np.zeros((0, 5)) if discs is None else np.asarray(discs, dtype=float)
        disc_t = _disc_ranges(x, y, cos, sin, discs)  # (B, J)
        nearest_disc = disc_t.min(axis=1, initial=np.inf)
        reach = max(c.obstacle_range, c.raytrace_range)
        hit_limits = np.minimum(nearest_disc, reach)
        clear_limits = np.minimum(nearest_disc, c.raytrace_range)
        grid = self.truth
        hit, cell, passed = backend.get().raycast(
            grid.blocked, grid.origin[0], grid.origin[1], grid.resolution, x, y, cos, sin,
            hit_limits, clear_limits)
        ranges = np.minimum(np.minimum(hit, nearest_disc), reach)  # no hit: the look range
        # a disc is seen when it is what a beam hits first, nearer than obstacle_range
        on_disc = (nearest_disc <= hit) & (nearest_disc < c.obstacle_range)
        self._visible = np.zeros(len(discs), dtype=bool)
        if len(discs):
            self._visible[np.unique(np.argmin(disc_t[on_disc], axis=1))] = True
        marks = cell[(hit < c.obstacle_range) & (cell >= 0) & (hit <= nearest_disc)]
        marked = self.marked & ~passed
        marked.ravel()[marks] = True
        seen = self.seen | passed | marked
        changed = not np.array_equal(marked, self.marked) or (
            c.track_unknown_space and not np.array_equal(seen, self.seen))
        self.marked, self.seen = marked, seen
        if changed:
            self.version += 1
        self.updates += 1
        self._last_time = float(time)
        self.last_scan = (x, y, angles, ranges)
        return changed

    def clear_outside(self, pose: np.ndarray, distance: float) -> None:
        """Forget every cell outside the square of side ``distance`` m centred on the robot
        (move_base's clear_costmap_recovery ``reset_distance``; 0: the whole costmap, as
        Nav2's ClearEntireCostmap)."""
        rows, cols = np.indices(self.truth.shape)
        centres = self.truth.cell_to_world(rows, cols)
        half = 0.5 * float(distance)
        keep = ((np.abs(centres[..., 0] - pose[0]) <= half)
                & (np.abs(centres[..., 1] - pose[1]) <= half))
        marked, seen = self.marked & keep, self.seen & keep
        if not (np.array_equal(marked, self.marked) and np.array_equal(seen, self.seen)):
            self.version += 1
        self.marked, self.seen = marked, seen

    def visible(self, discs: np.ndarray) -> np.ndarray:
        """The discs the last scan saw (the rows of ``discs``, (J', 5))."""
        discs = np.asarray(discs, dtype=float).reshape(-1, 5)
        if len(self._visible) != len(discs):
            return discs[:0]
        return discs[self._visible]

    def grid(self) -> GridMap:
        """The sensed grid: marks blocked (100), unknown cells -1 when tracking unknown
        space, else free (0); the true map's geometry, start, goal and name; built once per
        :attr:`version`."""
        if self._grid is None or self._grid[0] != self.version:
            occupancy = np.where(self.marked, 100, 0).astype(np.int8)
            if self.config.track_unknown_space:
                occupancy[~self.seen] = -1
            sensed = self.truth.with_metadata(occupancy=occupancy, moving_obstacles=())
            # the same exact clearance as GridMap's own tables, built for a few blocked cells
            object.__setattr__(sensed, "_clearance_tables", sparse_clearance_table(sensed))
            self._grid = (self.version, sensed)
        return self._grid[1]

    def world(self, discs: np.ndarray | None = None) -> World:
        """A :class:`World` over :meth:`grid` with the visible ``discs``."""
        visible = np.zeros((0, 5)) if discs is None else self.visible(discs)
        return World(self.grid(), visible)

    def summary(self) -> dict[str, Any]:
        """The episode's record: scans, grid versions, cells marked now, cells seen,
        and the share of the true obstacle cells marked."""
        truth = int(self.truth.blocked.sum())
        marked = int(self.marked.sum())
        return {"scans": self.updates, "versions": self.version, "cells_marked": marked,
                "cells_seen": int(self.seen.sum()),
                "obstacle_cells_marked": marked / truth if truth else 0.0}


SPARSE_TILE = 8  # cells per side of a tile sharing one candidate list


def sparse_clearance_table(grid: GridMap, *, tile: int = SPARSE_TILE) -> ClearanceTable:
    """The clearance table of a grid with few blocked cells, in a few ms (GridMap builds its
    own at ~2.5 µs per cell: 0.4 s for a BARN world, too slow to rebuild at every costmap
    change).

    The same lookup (:func:`mcdwa.backend.numpy_impl.static_clearance`: the minimum
    distance to the candidate squares of the point's framed cell), with candidate lists
    shared by the cells of a ``tile`` x ``tile`` block: a superset of the squares that can
    be nearest to a point of the block, so the minimum is the same exact distance. For a
    block B (clipped to the map rectangle, where lookups clip their points) and a square S,
    ``lower(B, S)`` is the smallest and ``upper(B, S)`` the largest distance from a point of
    B to S (at a corner of B: the distance to a square is convex). The nearest square of
    any point of B is within ``U = min_S upper(B, S)``, so every S with ``lower(B, S) <= U``
    is kept. The map edge (the frame ring) enters through the frame squares straight across
    from the block's rows and columns (a point's nearest frame square is the one across the
    nearest edge, in its own row or column), kept per side by the same test. The lists are
    the backend's :func:`~mcdwa.backend.numpy_impl.sparse_candidates` (numpy: a KD-tree on
    the squares' centres; numba: ring after ring of neighbouring blocks; the same lists).

    Parameters
    ----------
    grid : GridMap
    tile : int, keyword-only, >= 1

    Returns
    -------
    ClearanceTable
    """
    arrays = backend.get().sparse_candidates(grid.blocked, grid.bounds, grid.resolution,
                                             int(tile))
    return ClearanceTable(grid.bounds, grid.resolution, grid.shape[1] + 2, *arrays)


def make_costmap(truth: GridMap, sensing: Any, *, planner: str | None = None
                 ) -> SensedCostmap | None:
    """The episode's costmap, or None with sensing off."""
    config = get_sensing(sensing, planner=planner)
    return SensedCostmap(truth, config) if config.enabled else None


__all__ = ["PLANNER_SENSING", "SENSING_KEYS", "SensedCostmap", "SensingConfig",
           "get_sensing", "make_costmap"]
