"""Reading the core's small YAML data files (presets, robot profiles) with errors that name
the file, the line or key, and what is allowed."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, MutableMapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml

from mcdwa.dwa.params import ParameterError


def read_text(path: str | os.PathLike, what: str, error: type[ParameterError]) -> str:
    """The UTF-8 text of ``path``; ``error`` names the file (``what``: "preset file")."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start})") from None


def parse_yaml(text: str, source: str, error: type[ParameterError]) -> Any:
    """``yaml.safe_load(text)``; ``error`` names ``source`` and the line of a syntax error."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise error(f"{source}{line}: not valid YAML: "
                    f"{getattr(exc, 'problem', None) or exc}") from None


def check_keys(data: Any, keys: Sequence[str], source: str, what: str,
               error: type[ParameterError]) -> str:
    """Check that ``data`` is a mapping of only ``keys``; returns the prefix of every message
    about it, ``"<source>: "`` (``"<what>: "`` without a source). ``error`` otherwise."""
    where = f"{source}: " if source else f"{what}: "
    if not isinstance(data, Mapping):
        raise error(f"{where}a {what} must be a mapping with keys {', '.join(keys)}; "
                    f"got {type(data).__name__}")
    unknown = [str(key) for key in data if key not in keys]
    if unknown:
        raise error(f"{where}unknown key {unknown[0]!r}; allowed: {', '.join(keys)}")
    return where


T = TypeVar("T")


def register_named(registry: MutableMapping[str, T], item: T, kind: type,
                   function: str) -> T:
    """``registry[item.name] = item`` after checking ``item`` is a ``kind``; returns it."""
    if not isinstance(item, kind):
        raise TypeError(f"{function} expects a {kind.__name__}, got {type(item).__name__}")
    registry[item.name] = item
    return item


def shipped_files(folder: str, names: Sequence[str]) -> Iterator[tuple[str, str]]:
    """(text, source) of the package data files ``mcdwa/<folder>/<name>.yaml``, in order."""
    root = resources.files("mcdwa") / folder
    for name in names:
        yield (root / f"{name}.yaml").read_text(encoding="utf-8"), f"mcdwa/{folder}/{name}.yaml"
