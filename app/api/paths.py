"""Global path planning in the path process (:class:`~app.api.budget.PathPool`).

:func:`plan_in_child` runs in the child: it keeps the maps it is sent by content id (with
the clearance tables their searches build, least recently used dropped past
``CACHE_BYTES``), plans with :func:`app.api.service.global_path` and returns plain values.
:func:`remote_path` is the server's side: the same arguments and result as
``global_path``, computed there.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np

from mcdwa.maps.grid import GridMap

CACHE_BYTES = 1 << 30  # estimated memory of the maps the child keeps
_maps: OrderedDict[str, GridMap] = OrderedDict()


def _grid(map_id: str, encoded: tuple[bytes, bytes] | None) -> GridMap | None:
    from .state import grid_bytes
    from .store import decode_map

    grid = _maps.get(map_id)
    if grid is None:
        if encoded is None:
            return None
        grid = decode_map(*encoded)
    _maps[map_id] = grid
    _maps.move_to_end(map_id)
    while len(_maps) > 1 and sum(map(grid_bytes, _maps.values())) > CACHE_BYTES:
        _maps.popitem(last=False)
    return grid


def plan_in_child(map_id: str, encoded: tuple[bytes, bytes] | None, start: np.ndarray,
                  goal: np.ndarray, options: dict[str, Any]) -> tuple:
    """``("ok", GlobalPath)``, ``("missing",)`` (send the map) or ``("error", status, loc,
    msg, kind)``."""
    from .errors import ApiError
    from .service import global_path

    grid = _grid(map_id, encoded)
    if grid is None:
        return ("missing",)
    try:
        return ("ok", global_path(grid, start, goal, **options))
    except ApiError as exc:
        return ("error", exc.status, exc.loc, exc.msg, exc.kind)


def remote_path(pool: Any, map_id: str, grid: GridMap, start: np.ndarray, goal: np.ndarray,
                **options: Any) -> Any:
    """``global_path(grid, start, goal, **options)`` computed in ``pool``'s child (the map
    is sent only when the child does not hold it yet); ApiError as global_path raises it."""
    from .errors import ApiError
    from .store import encode_map

    answer = pool.call(plan_in_child, map_id, None, start, goal, options)
    if answer[0] == "missing":
        answer = pool.call(plan_in_child, map_id, encode_map(grid), start, goal, options)
    if answer[0] == "error":
        raise ApiError(*answer[1:])
    return answer[1]
