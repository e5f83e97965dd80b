"""Command line: ``mcdwa run``, ``mcdwa maps`` (and the surfaces' start commands)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .astar import NoPathError
from .grid import MapError
from .params import ParameterError
from .planners import PLANNER_NAMES, make_planner


def bundled_maps_dir() -> Path:
    """The map suite folder: $MCDWA_MAPS, the source checkout's maps/, or the installed copy."""
    if os.environ.get("MCDWA_MAPS"):
        return Path(os.environ["MCDWA_MAPS"])
    checkout = Path(__file__).resolve().parents[1] / "maps"
    if checkout.is_dir():
        return checkout
    return Path(sys.prefix) / "share" / "mcdwa" / "maps"


def bundled_maps() -> dict[str, Path]:
    """Map name -> YAML path for every bundled map, sorted by name."""
    folder = bundled_maps_dir()
    if not folder.is_dir():
        return {}
    return {path.stem: path for path in sorted(folder.glob("*.yaml"))}


def resolve_map(name_or_path: str) -> Path:
    """A file path as given, or a bundled map's name (without extension)."""
    path = Path(name_or_path)
    if path.exists():
        return path
    maps = bundled_maps()
    if name_or_path in maps:
        return maps[name_or_path]
    if path.suffix or os.sep in name_or_path:
        raise MapError(f"{name_or_path}: no such file")
    known = ", ".join(maps) or f"(none found in {bundled_maps_dir()})"
    raise MapError(f"{name_or_path!r} is neither a file nor a bundled map; bundled: {known}")


def parse_numbers(text: str, count: tuple[int, ...], name: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise ValueError(f"--{name} {text!r}: expected comma-separated numbers") from None
    if len(values) not in count:
        raise ValueError(f"--{name} {text!r}: expected {' or '.join(map(str, count))} numbers")
    return values


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``key=value`` strings -> dict (values are validated by the parameter model)."""
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--set {item!r}: expected key=value")
        overrides[key.strip()] = value.strip()
    return overrides


def _summary(metrics: dict) -> str:
    verdict = "reached the goal" if metrics["success"] else f"did not arrive ({metrics['reason']})"
    return (f"{verdict} in {metrics['TS']} steps: PL {metrics['PL']:.2f} m, "
            f"MSD {metrics['MSD']:.3f} m, PC {metrics['PC']:.3f} 1/m, "
            f"planning {metrics['planning_ms']:.2f} ms/cycle")


def cmd_run(args: argparse.Namespace) -> int:
    from .mapio import load_map
    from .sim import simulate

    grid = load_map(resolve_map(args.map), **({"resolution": args.resolution}
                                              if args.resolution else {}))
    planner = make_planner(args.planner, **parse_overrides(args.set))
    start = parse_numbers(args.start, (2, 3), "start") if args.start else grid.start
    goal = parse_numbers(args.goal, (2,), "goal") if args.goal else grid.goal
    if start is None or goal is None:
        raise ValueError(f"{args.map}: the map defines no start/goal; pass --start and --goal")
    if len(start) == 2:
        start = [*start, 0.0]
    episode = simulate(grid, start, goal, planner, max_steps=args.max_steps, seed=args.seed)
    if args.json:
        print(json.dumps({"map": grid.name, "planner": planner.name, "seed": args.seed,
                          "start": list(start), "goal": list(goal), **episode.metrics}))
    else:
        print(f"{planner.name} on {grid.name or args.map}: {_summary(episode.metrics)}")
    return 0


def cmd_maps(args: argparse.Namespace) -> int:
    from .mapio import load_map

    for name, path in bundled_maps().items():
        grid = load_map(path)
        print(f"{name}\t{grid.width:.0f}x{grid.height:.0f} m\t{grid.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mcdwa", description=__doc__)
    add_core_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def add_core_commands(sub: argparse._SubParsersAction) -> None:
    """Add the core's commands (run, maps, bench) to a subcommand table."""
    run = sub.add_parser("run", help="simulate one episode and print its metrics")
    run.add_argument("--map", required=True, help="map file (.yaml/.map) or bundled map name")
    run.add_argument("--planner", default="mc-dwa", choices=PLANNER_NAMES)
    run.add_argument("--start", help="x,y[,yaw] in metres/radians (default: the map's)")
    run.add_argument("--goal", help="x,y in metres (default: the map's)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="parameter or term-weight override, repeatable")
    run.add_argument("--max-steps", type=int, default=500)
    run.add_argument("--seed", type=int, default=None)
    run.add_argument("--resolution", type=float, help="cell size for MovingAI .map files, m")
    run.add_argument("--json", action="store_true", help="print the metrics as JSON")
    run.set_defaults(handler=cmd_run)

    maps = sub.add_parser("maps", help="list the bundled maps")
    maps.set_defaults(handler=cmd_maps)


def run_parsed(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command, turning known errors into exit code 2."""
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (MapError, ParameterError, NoPathError, ValueError) as error:
        print(f"mcdwa {args.command}: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and closed early
        sys.stderr.close()
        return 0


def main(argv: list[str] | None = None) -> int:
    return run_parsed(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
