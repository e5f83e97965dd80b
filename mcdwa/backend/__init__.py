"""The compute backend: one small set of array primitives, in numpy and in numba.

:mod:`mcdwa.backend.numpy_impl` and :mod:`mcdwa.backend.numba_impl` define the same
functions with the same signatures (:data:`PRIMITIVES`); each numba kernel does, element
for element, the same IEEE operations in the same order as its numpy twin (no fastmath,
no trigonometry inside a kernel), so both backends give the same bytes and the planner the
same decisions (``tests/test_kernels.py``). Callers make one call,
``backend.get().name(...)``, and never ask which backend runs.

The backend is chosen once per process: the environment variable ``MCDWA_BACKEND``
(``numba`` or ``numpy``), else numba when it is importable, else numpy. :func:`use`
switches it (for tests and benchmarks), as a context manager too.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType
from typing import NamedTuple

import numpy as np

ENV_VAR = "MCDWA_BACKEND"
NAMES = ("numba", "numpy")  # the preference order of the default
PRIMITIVES = ("cumulative_sum", "static_clearance", "clearance", "segment_bound",
              "polyline_distance",
              "project_onto_polyline", "curvature_ratio", "braking_slack_arc",
              "ramp_sequence", "unicycle", "footprint_margin", "footprint_disc_gap",
              "raycast", "clamp_accelerations", "sum_before_first", "path_align",
              "savitzky_golay", "row_mean", "peak_abs_product", "polyline_distance_max",
              "collision_nearest", "minmax_weigh", "first_negative", "best_two",
              "wrapped_abs", "nearest_point", "polyline_turns",
              "limit_margin", "change_margin", "sparse_candidates", "farthest_clear",
              "grid_graph")


def _load(name: str) -> ModuleType | None:
    """The backend module ``name``, or None when it cannot be imported (numba missing)."""
    try:
        return importlib.import_module(f"mcdwa.backend.{name}_impl")
    except ImportError:
        return None


def available() -> tuple[str, ...]:
    """The names of the backends that import here, in :data:`NAMES` order."""
    return tuple(name for name in NAMES if _load(name) is not None)


def _module(name: str) -> ModuleType:
    if name not in NAMES:
        raise ValueError(f"backend = {name!r}: use one of {', '.join(NAMES)} "
                         f"(also through the {ENV_VAR} environment variable)")
    module = _load(name)
    if module is None:
        raise ValueError(f"backend = {name!r} is not installed here; available: "
                         f"{', '.join(available())} (numba: pip install 'mcdwa[fast]')")
    return module


def _default() -> ModuleType:
    requested = os.environ.get(ENV_VAR, "").strip().lower()
    if requested:
        return _module(requested)
    return _module(available()[0])


class _Selection:
    """The process-wide choice (the one piece of module state; see :func:`use`)."""

    module: ModuleType | None = None


def get() -> ModuleType:
    """The backend in use: a module with every function of :data:`PRIMITIVES`."""
    if _Selection.module is None:
        _Selection.module = _default()
    return _Selection.module


class use:  # noqa: N801 - used like a function
    """Switch the process to backend ``name`` ("numba" or "numpy").

    ``use("numpy")`` switches until the next call; ``with use("numpy"): ...`` switches
    back on leaving the block.

    Raises
    ------
    ValueError
        An unknown name, or numba when it is not installed; the message lists the choices.
    """

    def __init__(self, name: str) -> None:
        self._previous = get()
        _Selection.module = _module(name)

    def __enter__(self) -> ModuleType:
        return get()

    def __exit__(self, *exc) -> None:
        _Selection.module = self._previous


def name() -> str:
    """The name of the backend in use ("numba" or "numpy")."""
    return get().NAME


class ClearanceTable(NamedTuple):
    """What a static-clearance lookup reads (built by :class:`mcdwa.maps.grid.GridMap`).

    The map framed by a ring of blocked cells; per framed cell, the blocked squares that can
    be nearest to one of its points: the first one's lower-left corner, and the others'
    corners cell after cell (``extra_count`` of them from ``extra_start``).

    Attributes
    ----------
    bounds : (x_min, y_min, x_max, y_max), the map rectangle, m
    resolution : float, m per cell
    framed_cols : int, columns of the framed grid (W + 2)
    corner_x, corner_y : ndarray of shape (framed cells,), m
    extra_count : ndarray of shape (framed cells,), int32
    extra_start : ndarray of shape (framed cells,), intp
    extra_x, extra_y : ndarray of shape (E,), m
    """

    bounds: tuple[float, float, float, float]
    resolution: float
    framed_cols: int
    corner_x: np.ndarray
    corner_y: np.ndarray
    extra_count: np.ndarray
    extra_start: np.ndarray
    extra_x: np.ndarray
    extra_y: np.ndarray


class OccupancyRows(NamedTuple):
    """What the polygon-footprint test reads (built by :class:`mcdwa.maps.grid.GridMap`).

    The map framed by a ring of blocked cells (the map edge is a wall), as per-row prefix
    counts of blocked cells: ``prefix[r, j]`` is the number of blocked cells among the
    first ``j`` cells of framed row ``r``, so the blocked cells of columns ``j0..j1`` of a
    row are ``prefix[r, j1 + 1] - prefix[r, j0]``; and their summed-area table:
    ``area[r, j]`` is the number of blocked cells in framed rows ``< r`` and columns ``< j``
    (a rectangle's count in four reads: the polygon test's bounding-box pre-check).

    Attributes
    ----------
    origin_x, origin_y : float, the lower-left corner of framed cell (0, 0), m
    resolution : float, m per cell
    prefix : ndarray of shape (H + 2, W + 3), int32
    area : ndarray of shape (H + 3, W + 3), int32
    """

    origin_x: float
    origin_y: float
    resolution: float
    prefix: np.ndarray
    area: np.ndarray
