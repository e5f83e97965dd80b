"""Pickling (and ``copy.deepcopy``) for frozen dataclasses that hold read-only mappings.

The presets, robot profiles and planners keep their options and parameters as
``types.MappingProxyType`` views, which ``pickle`` refuses. A class sets
``__reduce__ = reduce_frozen``: it is pickled as its fields, each read-only mapping as a
plain dict, and rebuilt through its constructor (so its checks run again) with those
mappings read-only once more. Caches kept beside the fields are left out and rebuilt.
"""

from __future__ import annotations

from dataclasses import fields
from types import MappingProxyType
from typing import Any


def reduce_frozen(self: Any) -> tuple:
    """``__reduce__`` of a frozen dataclass whose fields may be MappingProxyType views."""
    values = {field.name: getattr(self, field.name) for field in fields(self) if field.init}
    read_only = tuple(key for key, value in values.items()
                      if isinstance(value, MappingProxyType))
    return _rebuild, (type(self), {key: dict(value) if key in read_only else value
                                   for key, value in values.items()}, read_only)


def _rebuild(cls: type, values: dict[str, Any], read_only: tuple[str, ...]) -> Any:
    return cls(**{key: MappingProxyType(value) if key in read_only else value
                  for key, value in values.items()})
