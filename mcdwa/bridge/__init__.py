"""Tune here, deploy there: Nav2 and move_base parameter files in and out.

- :func:`import_nav2` / :func:`import_move_base`: a robot's parameter files -> a preset and
  a robot profile (:class:`ImportResult`, which names everything it could not map); Nav2's
  DWB (:mod:`mcdwa.bridge.nav2`) and MPPI (:mod:`mcdwa.bridge.nav2_mppi`) controllers;
- :func:`export_nav2` / :func:`export_move_base`: a preset on its robot -> the parameter
  tree those stacks load, plus the values they have no key for; :func:`export_text` as one
  YAML text (REST, viewer); :func:`merge_into` into a robot's bringup file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from mcdwa.bridge.common import BridgeError, ImportResult, read_tree
from mcdwa.bridge.move_base import export_move_base, import_move_base
from mcdwa.bridge.nav2 import DISTROS, export_nav2, import_nav2

__all__ = ["DISTROS", "FORMATS", "BridgeError", "ImportResult", "export_move_base",
           "export_nav2", "export_text", "import_move_base", "import_nav2", "merge_into",
           "merge_move_base", "write_import"]

FORMATS = ("nav2", "move-base")

# the files move_base's launch loads, and which part of the export each gets
MOVE_BASE_FILES = {"base_local_planner_params.yaml": "TrajectoryPlannerROS",
                   "costmap_common_params.yaml": "costmap_common_params",
                   "local_costmap_params.yaml": "local_costmap",
                   "move_base_params.yaml": "move_base"}


def write_import(result: ImportResult, folder: str | os.PathLike) -> tuple[Path, Path]:
    """Write the preset and its robot profile (named by the preset's ``robot``; an MPPI
    preset of a disc robot keeps the limits in its ``params`` and names none:
    ``<name>-robot.yaml``) into ``folder``; returns their paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    preset = folder / f"{result.preset['name']}.yaml"
    robot = folder / result.preset.get("robot", f"{result.preset['name']}-robot.yaml")
    robot.write_text(yaml.safe_dump(result.robot, sort_keys=False), encoding="utf-8")
    preset.write_text(yaml.safe_dump(result.preset, sort_keys=False), encoding="utf-8")
    return preset, robot


def write_move_base(tree: dict, folder: str | os.PathLike) -> list[Path]:
    """The move_base export as the files move_base's launch loads."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, part in MOVE_BASE_FILES.items():
        body = tree[part]
        if part in ("TrajectoryPlannerROS", "local_costmap"):
            body = {part: body}
        path = folder / name
        path.write_text(yaml.safe_dump(body, sort_keys=False), encoding="utf-8")
        written.append(path)
    return written


def export_text(planner, *, fmt: str = "nav2", distro: str = "humble",
                controller: str = "FollowPath") -> str:
    """The export as one YAML text: ``# not exported: ...`` comment lines for the values the
    target has no key for, then the parameter tree (the move_base export as one tree whose
    top-level keys are its files' parts). Raises BridgeError when the target cannot run
    the planner, or for an unknown ``fmt`` / ``distro``."""
    if fmt == "nav2":
        tree, lost = export_nav2(planner, controller=controller, distro=distro)
        target = f"Nav2 ({distro})"
    elif fmt == "move-base":
        tree, lost = export_move_base(planner)
        target = "move_base (base_local_planner)"
    else:
        raise BridgeError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
    head = [f"# {planner.name} exported by mcdwa for {target}"]
    head += [f"# not exported: {line}" for line in lost]
    return "\n".join(head) + "\n" + yaml.safe_dump(tree, sort_keys=False)


def merge_into(base: dict, tree: dict, *, controller: str = "FollowPath") -> dict:
    """A Nav2 params tree (a robot's bringup file) with the export ``tree`` merged in.

    Every exported key replaces the base's at the same nesting and the rest of the file is
    kept. The controller's block: with the same plugin, merged the same way (the base's
    keys the export does not write, such as goal tolerances, stay), and its critics list is
    the export's plus the base's critics this bridge does not map (RotateToGoal keeps its
    place and options); with another plugin, replaced whole (no key of the old plugin left
    behind). A costmap's ``plugins`` list keeps the base's layers (the export's missing
    ones appended)."""
    from mcdwa.bridge.nav2 import DWB_CRITICS
    from mcdwa.bridge.nav2_mppi import CRITICS as MPPI_CRITICS
    from mcdwa.bridge.nav2_mppi import critic_class

    known = set(DWB_CRITICS) | set(MPPI_CRITICS)
    block = ("controller_server", "ros__parameters", controller)

    def merge(into: dict, new: dict, path: tuple[str, ...]) -> dict:
        out = dict(into)
        for key, value in new.items():
            here = (*path, key)
            old = out.get(key)
            if here == block and isinstance(old, dict) and isinstance(value, dict):
                out[key] = merge(old, value, here) if old.get("plugin") == value.get(
                    "plugin") else value
            elif here == (*block, "critics") and isinstance(old, list):
                kept = [c for c in old if c in value or critic_class(str(c)) not in known]
                out[key] = kept + [c for c in value if c not in kept]
            elif isinstance(value, dict) and isinstance(old, dict):
                out[key] = merge(old, value, here)
            elif key == "plugins" and isinstance(value, list) and isinstance(old, list):
                out[key] = _kept_layers(old, value)
            else:
                out[key] = value
        return out

    if not isinstance(base, dict):
        raise BridgeError("--into: the bringup file must be a mapping (a Nav2 params file)")
    return merge(base, tree, ())


def _kept_layers(old: list, new: list) -> list:
    """A costmap's plugin list after a merge: the base's layers, then the export's that it
    lacks (Nav2 lists names; move_base lists ``{name, type}`` mappings, matched by name)."""
    def name(layer: Any) -> Any:
        return layer.get("name") if isinstance(layer, dict) else layer

    names = {name(layer) for layer in old}
    return old + [layer for layer in new if name(layer) not in names]


def merge_move_base(folder: str | os.PathLike, tree: dict) -> dict[str, Any]:
    """The move_base export merged into the robot's files in ``folder`` (the ones
    :data:`MOVE_BASE_FILES` names): file name -> merged document. Exported keys replace the
    file's, the rest is kept (an obstacle layer stays in ``plugins``)."""
    folder = Path(folder)
    out: dict[str, Any] = {}
    for filename, part in MOVE_BASE_FILES.items():
        body = tree[part]
        if part in ("TrajectoryPlannerROS", "local_costmap"):
            body = {part: body}
        path = folder / filename
        base = read_tree(path)[0] if path.is_file() else {}
        if not isinstance(base, dict):
            raise BridgeError(f"{path}: a move_base params file is a mapping")
        out[filename] = _merge_plain(base or {}, body)
    return out


def _merge_plain(base: dict, new: dict) -> dict:
    out = dict(base)
    for key, value in new.items():
        old = out.get(key)
        if isinstance(value, dict) and isinstance(old, dict):
            out[key] = _merge_plain(old, value)
        elif key == "plugins" and isinstance(value, list) and isinstance(old, list):
            out[key] = _kept_layers(old, value)
        else:
            out[key] = value
    return out
