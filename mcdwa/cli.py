"""Command line: ``mcdwa run``, ``maps``, ``bench`` (and the surfaces' start commands)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from mcdwa.astar import NoPathError
from mcdwa.dwa.params import ParameterError
from mcdwa.dwa.planners import BENCH_PLANNERS, make_planner, planner_names
from mcdwa.dwa.presets import is_preset_file
from mcdwa.dwa.robots import robot_names
from mcdwa.maps.bundled import SPLITS, bundled_maps, resolve_map, split_dir
from mcdwa.maps.grid import MapError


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


MAP_SUFFIXES = (".yaml", ".yml", ".map", ".world")  # .world: BARN Gazebo worlds


def find_maps(patterns: Sequence[str]) -> list[Path]:
    """Map files from folders, glob patterns or file paths, sorted, without duplicates.

    Parameters
    ----------
    patterns : sequence of str
        A folder (its ``*.yaml``, ``*.yml`` and ``*.map`` files), a glob
        pattern (``maps/dense_*.yaml``) or a file.

    Returns
    -------
    list of Path

    Raises
    ------
    ValueError
        A pattern that matches no map file (the message names it).
    """
    found: list[Path] = []
    for pattern in patterns:
        path = Path(pattern)
        if path.is_dir():
            matches = sorted(p for p in path.iterdir() if p.suffix.lower() in MAP_SUFFIXES)
        elif path.is_file():
            matches = [path]
        elif any(char in pattern for char in "*?["):
            root = Path(pattern).anchor or "."
            relative = str(Path(pattern).relative_to(root)) if Path(pattern).anchor else pattern
            matches = sorted(p for p in Path(root).glob(relative)
                             if p.is_file() and p.suffix.lower() in MAP_SUFFIXES)
        else:
            raise ValueError(f"--maps {pattern!r}: no such file or folder")
        if not matches:
            raise ValueError(f"--maps {pattern!r}: matched no map file "
                             f"({', '.join(MAP_SUFFIXES)})")
        found.extend(matches)
    unique = list(dict.fromkeys(p.resolve() for p in found))
    return sorted(unique, key=lambda p: (p.name, str(p)))


MAX_SEEDS = 1000  # seeds per run
MAX_SEED = 2**32 - 1


def map_paths_of(args: argparse.Namespace) -> list[Path]:
    """The maps of ``--maps`` or of the bundled ``--split`` (default train), not both."""
    if args.maps and args.split:
        raise ValueError("give --maps or --split, not both")
    return find_maps(args.maps or [str(split_dir(args.split or "train"))])


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"3"`` -> (0, 1, 2); ``"0,5,7"`` -> (0, 5, 7); ``"5,"`` -> (5,).

    Raises
    ------
    ValueError
        Not integers, a count outside 1..MAX_SEEDS, seeds outside 0..MAX_SEED or repeated
        seeds (the message names ``--seeds`` and the allowed range).
    """
    text = text.strip()
    allowed = (f"expected a count N in 1..{MAX_SEEDS} (seeds 0..N-1) or at most {MAX_SEEDS} "
               f"distinct comma-separated seeds in 0..{MAX_SEED}")
    try:
        if "," in text:
            seeds = tuple(int(part) for part in text.split(",") if part.strip())
        else:
            count = int(text)
            if not 1 <= count <= MAX_SEEDS:
                raise ValueError(f"--seeds {text!r}: {allowed}")
            seeds = tuple(range(count))
    except ValueError as error:
        if "--seeds" in str(error):
            raise
        raise ValueError(f"--seeds {text!r}: {allowed}") from None
    if (not seeds or len(seeds) > MAX_SEEDS or any(not 0 <= seed <= MAX_SEED for seed in seeds)
            or len(set(seeds)) != len(seeds)):
        raise ValueError(f"--seeds {text!r}: {allowed}")
    return seeds


def parse_planners(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """Comma-separated preset names or files (None: BENCH_PLANNERS), order kept.

    Raises
    ------
    ValueError
        An unknown or repeated name (the message lists the known ones), or a missing file.
    """
    if text is None:
        return BENCH_PLANNERS
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    known = planner_names()  # both families
    unknown = [n for n in names if n not in known and not is_preset_file(n)]
    if unknown or not names:
        raise ValueError(f"--planners: unknown planner {', '.join(map(repr, unknown)) or '(none)'}"
                         f"; known: {', '.join(known)}, or a preset file (.yaml)")
    missing = [n for n in names if n not in known and not Path(n).is_file()]
    if missing:
        raise ValueError(f"--planners: no such preset file {missing[0]!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"--planners {text!r}: a planner is listed twice")
    return tuple(names)


def _summary(metrics: dict) -> str:
    verdict = "reached the goal" if metrics["success"] else f"did not arrive ({metrics['reason']})"
    return (f"{verdict} in {metrics['TS']} steps: PL {metrics['PL']:.2f} m, "
            f"MSD {metrics['MSD']:.3f} m, PC {metrics['PC']:.3f} 1/m, "
            f"planning {metrics['planning_ms']:.2f} ms/cycle")


def add_robot_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--robot NAME|file.yaml``: a robot profile (mcdwa/robots/*.yaml or a file)."""
    parser.add_argument("--robot", default=None, metavar="NAME_OR_YAML",
                        help=f"robot profile ({', '.join(robot_names())}) or a profile YAML "
                        f"file: {help_text}")


ROBOT_HELP = ("limits, accelerations, radius and control period; the preset's params and "
              "--set apply on top (default: the preset's robot, else table-i)")


def cmd_run(args: argparse.Namespace) -> int:
    from mcdwa.experiments.sim import simulate
    from mcdwa.maps.formats import load_map

    grid = load_map(resolve_map(args.map), **({"resolution": args.resolution}
                                              if args.resolution else {}))
    planner = make_planner(args.planner, robot=args.robot, **parse_overrides(args.set))
    start = parse_numbers(args.start, (2, 3), "start") if args.start else grid.start
    goal = parse_numbers(args.goal, (2,), "goal") if args.goal else grid.goal
    if start is None or goal is None:
        raise ValueError(f"{args.map}: the map defines no start/goal; pass --start and --goal")
    if len(start) == 2:
        start = [*start, 0.0]
    from mcdwa.nav import get_navigator
    from mcdwa.sensing import get_sensing

    navigator = get_navigator(args.navigator, planner=args.planner)
    sensing = get_sensing(args.sensing, planner=args.planner)
    episode = simulate(grid, start, goal, planner, max_steps=args.max_steps, seed=args.seed,
                       navigator=navigator, sensing=sensing if sensing.enabled else None)
    nav = episode.navigation
    if args.json:
        print(json.dumps({"map": grid.name, "planner": planner.name,
                          "robot": None if planner.robot is None else planner.robot.name,
                          "seed": args.seed,
                          "start": list(start), "goal": list(goal), **episode.metrics,
                          "navigator": navigator.name, "navigation": nav,
                          "sensing": sensing.name, "sensed": episode.sensing}))
    else:
        print(f"{planner.name} on {grid.name or args.map}: {_summary(episode.metrics)}")
        if nav is not None:
            kinds = ", ".join(f"{k} x{n}" for k, n in nav["recovery_kinds"].items()) or "none"
            print(f"navigator {navigator.name}: {nav['replans']} re-plans, "
                  f"{nav['recoveries']} recoveries ({kinds}), "
                  f"{nav['recovery_time']:.1f} s in recoveries")
        if episode.sensing is not None:
            seen = episode.sensing
            print(f"sensing on: {seen['scans']} scans, {seen['cells_seen']} cells seen, "
                  f"{seen['cells_marked']} marked at the end "
                  f"({100 * seen['obstacle_cells_marked']:.1f} % of the obstacle cells)")
    return 0


def cmd_maps(args: argparse.Namespace) -> int:
    from mcdwa.maps.formats import load_map

    for name, path in bundled_maps().items():
        grid = load_map(path)
        split = path.parent.name if path.parent.name in SPLITS else "-"
        print(f"{name}\t{split}\t{grid.width:.0f}x{grid.height:.0f} m\t{grid.description}")
    return 0


def _bench_progress(quiet: bool):
    """A stderr counter (rewritten in place) when stderr is a terminal, else None."""
    if quiet or not sys.stderr.isatty():
        return None
    began = time.perf_counter()

    def show(maps_done: int, maps_total: int, episodes: int) -> None:
        end = "\n" if maps_done == maps_total else ""
        print(f"\rbench: {maps_done}/{maps_total} maps, {episodes} episodes, "
              f"{time.perf_counter() - began:.0f} s", end=end, file=sys.stderr, flush=True)
    return show


def cmd_bench(args: argparse.Namespace) -> int:
    from mcdwa.experiments import bench
    from mcdwa.experiments.ablation import ablation_variants
    from mcdwa.experiments.aggregate import aggregate, default_reference
    from mcdwa.experiments.output import summary_markdown, to_jsonable, write_outputs

    if args.protocol == "barn":
        return _bench_barn(args)
    if args.runs is not None:
        raise ValueError("--runs is for --protocol barn; use --seeds N")
    map_paths = map_paths_of(args)
    seeds = parse_seeds(args.seeds)
    overrides = parse_overrides(args.set)
    variants = []
    if args.ablate is not None:
        if args.planners is not None:
            raise ValueError("--ablate runs one planner and its variants; drop --planners")
        base = parse_planners(args.ablate)
        if len(base) != 1:
            raise ValueError(f"--ablate {args.ablate!r}: give one planner")
        variants = ablation_variants(base[0], overrides)
        planners = base + tuple(v.label for v in variants)
    else:
        planners = parse_planners(args.planners)
    reference = args.reference or default_reference(planners)
    if reference not in planners:
        raise ValueError(f"--reference {reference!r} is not in the run; planners: "
                         f"{', '.join(planners)}")
    if args.resolution is not None and not args.resolution > 0:
        raise ValueError(f"--resolution must be > 0 m, got {args.resolution}")
    if args.scen is not None and not Path(args.scen).is_file():
        raise ValueError(f"--scen {args.scen!r}: no such file")
    if args.address and args.executor != "ray":
        raise ValueError("--address needs --executor ray")
    report_maps = [m.strip() for m in (args.report_maps or "").split(",") if m.strip()]
    if report_maps and not args.report:
        raise ValueError("--report-maps needs --report DIR")
    tasks = bench.make_tasks(
        map_paths, planners, seeds, overrides=overrides, variants=variants,
        max_steps=args.max_steps, resolution=args.resolution, start_goal=args.start_goal,
        scen_path=args.scen, pairs=args.episodes_per_map, sample_seed=args.sample_seed,
        min_distance=args.min_distance, keep_trajectories=bool(args.report), robot=args.robot,
        navigator=args.navigator, sensing=args.sensing)
    if args.report:  # fail before the run if matplotlib is missing
        from mcdwa.experiments import report
        report.require_matplotlib()
    result = bench.run_tasks(tasks, executor=args.executor, workers=args.workers,
                             address=args.address, progress=_bench_progress(args.quiet))
    command = "mcdwa " + shlex.join(args.argv) if args.argv is not None else None
    settings = {"command": command, "maps": [str(p) for p in map_paths],
                "planners": list(planners), "seeds": list(seeds),
                "overrides": overrides, "robot": args.robot, "max_steps": args.max_steps,
                "reference": reference, "ablate": args.ablate,
                "start_goal": args.start_goal, "episodes_per_map": args.episodes_per_map,
                "sample_seed": args.sample_seed, "executor": args.executor,
                "navigator": args.navigator, "sensing": args.sensing}
    descriptions = {v.label: v.description for v in variants}
    table = aggregate(result.rows, planners, reference=reference)
    files = write_outputs(result, args.out, planners, settings=settings, reference=reference,
                          variants=descriptions, table=table)
    errors = [row for row in result.rows if row["reason"] == "error"]
    if errors:
        print(f"mcdwa bench: warning: {len(errors)} of {len(result.rows)} episodes ended in an "
              f"error (reason 'error' in episodes.csv), first: {errors[0]['map']} "
              f"{errors[0]['planner']}: {errors[0]['message']}", file=sys.stderr)
    if args.report:
        report_path = report.write_report(args.report, result, table, planners,
                                          maps=report_maps or None, command=command,
                                          variants=descriptions)
        files["report"] = report_path
    if args.json:
        print(json.dumps(to_jsonable(table)))
    else:
        print(summary_markdown(table, paper=False, variants=descriptions), end="")
        print(f"\n{len(result.rows)} episodes on {len(map_paths)} maps in "
              f"{result.wall_time:.1f} s; wrote " + ", ".join(str(p) for p in files.values()))
    return 0


def _bench_barn(args: argparse.Namespace) -> int:
    """``mcdwa bench --protocol barn``: BARN worlds, start, goal, end conditions and metric."""
    from mcdwa.experiments import barn, bench
    from mcdwa.experiments.aggregate import aggregate, default_reference
    from mcdwa.experiments.output import summary_markdown, to_jsonable, write_outputs

    if not args.maps:
        raise ValueError("--protocol barn needs --maps: a folder of BARN world_N.world files "
                         "(../shared/fixtures/barn/worlds, or jackal_helper/worlds/BARN in a "
                         "clone of the BARN repository)")
    refused = [flag for flag, used in (
        ("--ablate", args.ablate is not None), ("--scen", args.scen is not None),
        ("--start-goal", args.start_goal != "auto"), ("--episodes-per-map",
                                                     args.episodes_per_map != 1),
        ("--max-steps", args.max_steps != 500), ("--seeds", args.seeds != "1")) if used]
    if refused:
        raise ValueError(f"--protocol barn fixes the start, goal and 100 s timeout and counts "
                         f"runs with --runs; drop {', '.join(refused)}")
    if args.resolution is not None and not args.resolution > 0:
        raise ValueError(f"--resolution must be > 0 m, got {args.resolution}")
    if args.address and args.executor != "ray":
        raise ValueError("--address needs --executor ray")
    report_maps = [m.strip() for m in (args.report_maps or "").split(",") if m.strip()]
    if report_maps and not args.report:
        raise ValueError("--report-maps needs --report DIR")
    worlds = barn.select_worlds(find_maps(args.maps), args.split)
    runs = 1 if args.runs is None else args.runs
    planners = parse_planners(args.planners)
    reference = args.reference or default_reference(planners)
    if reference not in planners:
        raise ValueError(f"--reference {reference!r} is not in the run; planners: "
                         f"{', '.join(planners)}")
    user = parse_overrides(args.set)
    tasks = barn.make_barn_tasks(worlds, planners, runs, overrides=user,
                                 resolution=args.resolution,
                                 keep_trajectories=bool(args.report),
                                 navigator=args.navigator, robot=args.robot,
                                 sensing="on" if args.sensing is None else args.sensing)
    if args.report:
        from mcdwa.experiments import report
        report.require_matplotlib()
    result = bench.run_tasks(tasks, executor=args.executor, workers=args.workers,
                             address=args.address, progress=_bench_progress(args.quiet),
                             runner=barn.run_barn_task)
    command = "mcdwa " + shlex.join(args.argv) if args.argv is not None else None
    settings = {"command": command, "protocol": "barn", "maps": [str(p) for p in worlds],
                "split": args.split, "planners": list(planners), "runs": runs,
                "overrides": barn.barn_overrides(user), "user_overrides": user,
                "reference": reference, "resolution": args.resolution,
                "executor": args.executor, "navigator": args.navigator,
                "navigators": {p: barn.barn_navigator(args.navigator, p).name
                               for p in planners},
                "robot": args.robot or barn.BARN_ROBOT,
                "sensing": "on" if args.sensing is None else args.sensing}
    table = aggregate(result.rows, planners, reference=reference)
    summary = barn.barn_summary(result.rows, planners)
    preface = barn.barn_markdown(summary)
    files = write_outputs(result, args.out, planners, settings=settings, reference=reference,
                          table=table, extra={"barn": summary}, preface=preface)
    files["barn_csv"] = barn.write_barn_csv(result.rows, Path(args.out) / "barn_episodes.csv")
    errors = [row for row in result.rows if row["reason"] == "error"]
    if errors:
        print(f"mcdwa bench: warning: {len(errors)} of {len(result.rows)} episodes ended in an "
              f"error (reason 'error' in episodes.csv), first: {errors[0]['map']} "
              f"{errors[0]['planner']}: {errors[0]['message']}", file=sys.stderr)
    if args.report:
        files["report"] = report.write_report(args.report, result, table, planners,
                                              maps=report_maps or None, command=command)
    if args.json:
        print(json.dumps(to_jsonable({"barn": summary, "planners": table})))
    else:
        print(preface + "\n" + summary_markdown(table, paper=False), end="")
        print(f"\n{len(result.rows)} episodes on {len(worlds)} BARN worlds in "
              f"{result.wall_time:.1f} s; wrote " + ", ".join(str(p) for p in files.values()))
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from mcdwa.experiments import tune
    from mcdwa.experiments.aggregate import aggregate
    from mcdwa.experiments.bench import make_tasks, run_tasks
    from mcdwa.experiments.output import summary_markdown

    seeds = parse_seeds(args.seeds)
    if args.protocol == "barn":
        maps = _tune_barn_worlds(args)
    else:
        maps = map_paths_of(args)
    if args.address and args.executor != "ray":
        raise ValueError("--address needs --executor ray")
    if args.evaluate and args.protocol == "barn":
        raise ValueError("--evaluate with --protocol barn: run mcdwa bench --protocol barn "
                         "--split barn-val --planners BASELINE,TUNED.yaml instead")
    if args.evaluate:
        tuned = make_planner(args.evaluate, robot=args.robot)  # a preset file (or name)
        baseline = args.baseline or tuned.name.removesuffix("-tuned")
        planners = parse_planners([baseline, args.evaluate])
        tasks = make_tasks(maps, planners, seeds, max_steps=args.max_steps, robot=args.robot,
                           navigator=args.navigator, sensing=args.sensing)
        result = run_tasks(tasks, executor=args.executor, workers=args.workers,
                           address=args.address, progress=_bench_progress(args.quiet))
        print(summary_markdown(aggregate(result.rows, planners), paper=False), end="")
        return 0
    if not args.planner:
        raise ValueError("--planner is required (or --evaluate PRESET)")
    planner = make_planner(args.planner, robot=args.robot)
    space = (tune.load_space(args.space, planner) if args.space
             else tune.default_space(planner))
    request = tune.TuneRequest(
        planner=args.planner, maps=maps, seeds=seeds, trials=args.trials,
        objective=tune.Objective.parse(args.objective), space=space,
        out=Path(args.out or f"tune-{planner.name}"), seed=args.sampler_seed,
        max_steps=args.max_steps, executor=args.executor, workers=args.workers,
        address=args.address, resume=args.resume, halving=args.halving, robot=args.robot,
        parallel_trials=args.parallel_trials, storage=args.storage, navigator=args.navigator,
        sensing=args.sensing, protocol=args.protocol)
    tune.check_request(request)
    began = time.perf_counter()
    finished: list[int] = []  # finished-trial counts seen by the progress callback

    def progress(done: int, wanted: int, best: str) -> None:
        finished.append(done)
        if args.quiet:
            return
        rate = len(finished) / (time.perf_counter() - began)  # trials per second, this run
        print(f"\rmcdwa tune: trial {done}/{wanted}  best {best}  "
              f"ETA {(wanted - done) / rate / 60:.1f} min", end="", file=sys.stderr, flush=True)

    stop = threading.Event()

    def on_ctrl_c(signum, frame) -> None:  # the first ends the running trial at its next
        if stop.is_set():                   # finished map; a second one stops at once
            signal.default_int_handler(signum, frame)
        stop.set()
        print("\nmcdwa tune: stopping after the running maps (Ctrl-C again to stop now)",
              file=sys.stderr, flush=True)

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, on_ctrl_c) if in_main_thread else None
    try:
        study = tune.run_study(request, progress=progress, stop=stop)
    except KeyboardInterrupt:
        study = tune.open_study(dataclasses.replace(request, resume=True))
        files = tune.write_outputs(study, request)
        print(f"\nmcdwa tune: interrupted; finished trials are kept in {request.out}/study.db "
              f"(continue with --resume); wrote {', '.join(map(str, files.values()))}",
              file=sys.stderr)
        return 130
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, previous)
    if not args.quiet:
        print(file=sys.stderr)
    files = tune.write_outputs(study, request)
    try:
        files["report"] = tune.write_report(study, request)
    except ImportError:
        print("mcdwa tune: matplotlib is not installed: no report.md (pip install "
              "'mcdwa[report]')", file=sys.stderr)
    best = tune.best_trial(study, request.objective)
    print(f"best trial {best.number}: {tune.describe(request.objective, tune.metrics_of(best))}; "
          f"wrote {', '.join(map(str, files.values()))}")
    return 0


def _tune_barn_worlds(args: argparse.Namespace) -> list[Path]:
    """The BARN worlds a ``--protocol barn`` study tunes on: barn-train of ``--maps``."""
    from mcdwa.experiments import barn

    if not args.maps:
        raise ValueError("--protocol barn needs --maps: a folder of BARN world_N.world files "
                         "(../shared/fixtures/barn/worlds)")
    split = args.split or "barn-train"
    if split != "barn-train":
        raise ValueError(f"--split {split}: a BARN study tunes on barn-train only (barn-val "
                         "is for choosing between tuned presets, barn-test for judging)")
    if args.max_steps != 500:
        raise ValueError("--protocol barn fixes the 100 s timeout; drop --max-steps")
    return barn.select_worlds(find_maps(args.maps), split)


def cmd_import(args: argparse.Namespace) -> int:
    from mcdwa import bridge

    if args.format == "nav2":
        if len(args.files) != 1:
            raise ValueError("import nav2 takes one params file")
        result = bridge.import_nav2(args.files[0], controller=args.controller, name=args.name)
    else:
        result = bridge.import_move_base(args.files, name=args.name)
    if args.strict:
        result.check_strict(", ".join(args.files))
    preset, robot = bridge.write_import(result, args.out)
    make_planner(str(preset))  # the preset runs (raises naming the key otherwise)
    for line in result.unmapped:
        print(f"not mapped: {line}", file=sys.stderr)
    for line in result.ignored:
        print(f"not the local planner's: {line}", file=sys.stderr)
    print(f"wrote {preset} and {robot} ({len(result.unmapped)} value(s) not mapped)")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    import yaml

    from mcdwa import bridge

    planner = make_planner(args.planner, robot=args.robot)
    if args.format == "nav2":
        tree, lost = bridge.export_nav2(planner, controller=args.controller,
                                        distro=args.distro)
    else:
        tree, lost = bridge.export_move_base(planner)
    if lost and args.strict:
        raise ValueError(f"--strict: {args.format} has no key for: " + "; ".join(lost))
    if args.into and args.format == "move-base":
        if not args.out:
            raise ValueError("export move-base --into DIR needs --out DIR")
        merged = bridge.merge_move_base(args.into, tree)
        Path(args.out).mkdir(parents=True, exist_ok=True)
        for filename, body in merged.items():
            (Path(args.out) / filename).write_text(yaml.safe_dump(body, sort_keys=False),
                                                   encoding="utf-8")
        print(f"wrote {', '.join(str(Path(args.out) / f) for f in merged)}")
        return 0
    if args.into:
        base, _ = bridge.common.read_tree(args.into)
        tree = bridge.merge_into(base, tree, controller=args.controller)
    for line in lost:
        print(f"not exported: {line}", file=sys.stderr)
    if args.format == "move-base" and args.out:
        written = bridge.write_move_base(tree, args.out)
        print(f"wrote {', '.join(map(str, written))}")
    elif args.out:
        Path(args.out).write_text(yaml.safe_dump(tree, sort_keys=False), encoding="utf-8")
        print(f"wrote {args.out}")
    else:
        print(yaml.safe_dump(tree, sort_keys=False), end="")
    return 0


def cmd_transfer(args: argparse.Namespace) -> int:
    from mcdwa.experiments.transfer import mean_score, read_rows, transfer

    try:
        generated = mean_score(read_rows(args.generated), "success")
        real = mean_score(read_rows(args.real), args.score)
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"mcdwa transfer: {exc}") from None
    result = transfer(generated, real)
    if not result.entries:
        raise SystemExit("mcdwa transfer: no planner is in both benches")
    print(result.to_markdown(real_label=f"BARN ({args.score})"))
    return 0


SENSING_HELP = ("on: the planners see the map only through a laser (BARN's: 720 beams over "
                "270°, obstacle_range 2.5 m, raytrace_range 3.0 m) and plan on the costmap it "
                "builds; contacts are checked on the true map (default: the planner's own, "
                "on for move-base-dwa, else off; on under --protocol barn)")
NAVIGATOR_HELP = ("navigator around the planner (mcdwa.nav): none, move-base, nav2 or a YAML "
                  "file (default: the planner's own, move-base for move-base-dwa, else none; "
                  "under --protocol barn each stack's: nav2 for MPPI and dwb, move-base for "
                  "move-base-dwa and ros-dwa, else none)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mcdwa", description=__doc__)
    add_core_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def add_core_commands(sub: argparse._SubParsersAction) -> None:
    """Add the core's commands (run, maps, bench) to a subcommand table."""
    run = sub.add_parser("run", help="simulate one episode and print its metrics")
    run.add_argument("--map", required=True, help="map file (.yaml/.map) or bundled map name")
    run.add_argument("--planner", default="mc-dwa", metavar="NAME_OR_YAML",
                     help=f"preset name ({', '.join(planner_names())}, or any registered one) "
                     "or a preset YAML file (default mc-dwa)")
    run.add_argument("--start", help="x,y[,yaw] in metres/radians (default: the map's)")
    run.add_argument("--goal", help="x,y in metres (default: the map's)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="parameter, term weight (KEY is a term key) or term option "
                     "(KEY is <term>.<option>) override, repeatable")
    add_robot_argument(run, ROBOT_HELP)
    run.add_argument("--max-steps", type=int, default=500)
    run.add_argument("--navigator", metavar="NAME_OR_YAML", help=NAVIGATOR_HELP)
    run.add_argument("--sensing", choices=("on", "off"), default=None, help=SENSING_HELP)
    run.add_argument("--seed", type=int, default=None)
    run.add_argument("--resolution", type=float, help="cell size for MovingAI .map files, m")
    run.add_argument("--json", action="store_true", help="print the metrics as JSON")
    run.set_defaults(handler=cmd_run)

    bench = sub.add_parser(
        "bench", help="run planners x maps x seeds; write episode rows and the aggregate table",
        description="Run every planner on every map (and seed), in parallel; write "
        "episodes.csv / episodes.json (one row per episode) and summary.json / summary.md "
        "(per planner: success, collision, stuck and timeout rates with Wilson 95 % intervals; "
        "MSD, PL, PC, PC_eq12, TS and jerk means with bootstrap 95 % intervals over its own "
        "successes and over the episodes every planner solved; success paired with the "
        "--reference planner, exact McNemar test) to --out.")
    bench.add_argument("--maps", action="append", metavar="DIR_OR_GLOB",
                       help="folder of .yaml/.map files, glob or file; repeatable "
                       "(default: the bundled train split)")
    bench.add_argument("--split", metavar="SPLIT",
                       help=f"a bundled suite: {' or '.join(SPLITS)} (default train; settings "
                       "are chosen on train, test is for judging); under --protocol barn, "
                       "the worlds of --maps in barn-train (6k+1), barn-val (6k+4), "
                       "barn-test (6k: the challenge's test worlds) or barn-all")
    bench.add_argument("--protocol", choices=("default", "barn"), default="default",
                       help="barn: BARN's start (-2.25, 3), goal (-2.25, 13), 1 m success "
                       "radius, 100 s timeout, metric and Jackal limits, on the BARN "
                       ".world files of --maps (docs/DECISIONS.md, BARN protocol)")
    bench.add_argument("--runs", type=int, default=None, metavar="N",
                       help="--protocol barn: runs per world (default 1); run 0 starts at "
                       "BARN's start, run k > 0 up to 0.1 m and 0.1 rad away")
    bench.add_argument("--planners", help=f"comma-separated preset names or files, of "
                       f"{', '.join(planner_names())} (default: {','.join(BENCH_PLANNERS)})")
    bench.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="parameter or term-weight override for every planner, repeatable")
    add_robot_argument(bench, "every planner runs on it; " + ROBOT_HELP)
    bench.add_argument("--seeds", default="1",
                       help="N (seeds 0..N-1) or a comma list such as 0,5,7 (default 1: seed "
                       "0); a seed shifts the moving obstacles' phases and, except seed 0, "
                       "moves the start by up to 0.1 m and 0.1 rad")
    bench.add_argument("--ablate", metavar="NAME_OR_YAML",
                       help="run this planner and one variant per component it has, each "
                       "removed or made classic (instead of --planners)")
    bench.add_argument("--reference", metavar="NAME",
                       help="planner the others are paired with on success (default mc-dwa "
                       "if in the run, else the first)")
    bench.add_argument("--max-steps", type=int, default=500, help="step limit (Table I: 500)")
    bench.add_argument("--navigator", metavar="NAME_OR_YAML", help=NAVIGATOR_HELP)
    bench.add_argument("--sensing", choices=("on", "off"), default=None, help=SENSING_HELP)
    bench.add_argument("--workers", type=int, default=None,
                       help="local processes (default: CPU count; 1 = no pool)")
    bench.add_argument("--executor", choices=("local", "ray"), default="local")
    bench.add_argument("--address", help="Ray cluster address (with --executor ray)")
    bench.add_argument("--out", default="bench-results", help="output folder (default "
                       "bench-results)")
    bench.add_argument("--json", action="store_true",
                       help="print the aggregate (planner -> metrics) as JSON, nothing else")
    bench.add_argument("--report", metavar="DIR",
                       help="also write DIR/report.md with PNG figures (needs matplotlib)")
    bench.add_argument("--report-maps", metavar="NAMES",
                       help="comma-separated maps to draw (default: one per category)")
    bench.add_argument("--resolution", type=float, help="cell size for MovingAI .map files "
                       "(and for BARN worlds: default 0.025), m")
    bench.add_argument("--start-goal", choices=("auto", "map", "scen", "sample"),
                       default="auto", help="where start/goal come from (default auto: the "
                       "map's own, else a .scen file, else sampled)")
    bench.add_argument("--scen", help="MovingAI .scen file (default: foo.map.scen next to "
                       "foo.map)")
    bench.add_argument("--episodes-per-map", type=int, default=1, metavar="N",
                       help="start/goal pairs per map from .scen rows or sampling (default 1; "
                       "a map's own start/goal is one pair)")
    bench.add_argument("--sample-seed", type=int, default=0, help="seed of sampled pairs")
    bench.add_argument("--min-distance", type=float, default=None, metavar="M",
                       help="shortest start-goal distance of a sampled pair, m "
                       "(default: a quarter of the map diagonal)")
    bench.add_argument("--quiet", action="store_true", help="no progress on stderr")
    bench.set_defaults(handler=cmd_bench)

    tune = sub.add_parser(
        "tune", help="search a planner's weights and options over a map suite (Optuna)",
        description="Optuna (TPE, seeded) over the planner's term weights and tunable "
        "options; each trial is a batch of bench episodes on the bench executor. Writes "
        "study.db (resumable), best.yaml (a preset file), trials.csv and report.md to --out.")
    tune.add_argument("--planner", help=f"preset name ({', '.join(planner_names())}) or "
                      "file to tune")
    tune.add_argument("--maps", action="append", metavar="DIR_OR_GLOB",
                      help="as for bench (default: the train split)")
    tune.add_argument("--split", metavar="SPLIT", help=f"{' or '.join(SPLITS)} (default train); "
                      "under --protocol barn only barn-train (the default there): barn-val "
                      "is for choosing between tuned presets, barn-test for judging")
    tune.add_argument("--protocol", choices=("default", "barn"), default="default",
                      help="barn: the trials run BARN's protocol on the .world files of --maps "
                      "(as mcdwa bench --protocol barn; --seeds N is runs 0..N-1); with "
                      "--objective barn_metric")
    tune.add_argument("--trials", type=int, default=50,
                      help="finished (complete or pruned) trials wanted (>= 1)")
    tune.add_argument("--seeds", default="1", help="as for bench (default 1: seed 0)")
    tune.add_argument("--objective", default="success,-TS",
                      help="signed metrics in priority order (default success,-TS), or a "
                      "weighted sum when any has a coefficient (success,-0.0001*TS); metrics: "
                      "success, collision, stuck, timeout, MSD, PL, PC, PC_eq12, TS, "
                      "jerk_linear, jerk_angular, barn_metric (--protocol barn: BARN's mean "
                      "metric, failures scoring 0)")
    tune.add_argument("--halving", type=int, default=0, metavar="MAPS",
                      help="successive halving (Optuna SuccessiveHalvingPruner): a trial runs "
                      "MAPS maps, then 3x as many while it stays in the best third; needs "
                      "one metric or a weighted sum")
    tune.add_argument("--parallel-trials", type=int, default=1, metavar="N",
                      help="ask N trials at once (TPE with a constant liar) and run their "
                      "episodes in one batch on the executor, so a cluster stays busy; the "
                      "study is the same for the same seed and N (default 1)")
    tune.add_argument("--storage", metavar="URL", help="Optuna storage: journal:FILE (or a "
                      ".log file; shareable on a network file system), redis://HOST:PORT, or "
                      "an RDB URL (postgresql://..., sqlite:///FILE); default <out>/study.db. "
                      "--resume continues a study from another machine")
    tune.add_argument("--space", help="YAML file narrowing or widening the search space")
    add_robot_argument(tune, "the trials run on it and best.yaml names it; " + ROBOT_HELP)
    tune.add_argument("--out", help="output folder (default tune-<planner>)")
    tune.add_argument("--resume", action="store_true", help="continue the study in --out")
    tune.add_argument("--sampler-seed", type=int, default=0, help="TPE sampler seed")
    tune.add_argument("--max-steps", type=int, default=500)
    tune.add_argument("--navigator", metavar="NAME_OR_YAML", help=NAVIGATOR_HELP)
    tune.add_argument("--sensing", choices=("on", "off"), default=None, help=SENSING_HELP)
    tune.add_argument("--workers", type=int, default=None)
    tune.add_argument("--executor", choices=("local", "ray"), default="local")
    tune.add_argument("--address", help="Ray cluster address (with --executor ray)")
    tune.add_argument("--evaluate", metavar="PRESET",
                      help="instead of tuning: run PRESET and its untuned preset on the maps")
    tune.add_argument("--baseline", help="with --evaluate: the untuned preset (default: "
                      "PRESET's name without -tuned)")
    tune.add_argument("--quiet", action="store_true", help="no progress on stderr")
    tune.set_defaults(handler=cmd_tune)

    maps = sub.add_parser("maps", help="list the bundled maps")
    maps.set_defaults(handler=cmd_maps)

    imports = sub.add_parser("import", help="a Nav2 or move_base params file -> a preset and "
                             "a robot profile")
    imports.add_argument("format", choices=("nav2", "move-base"))
    imports.add_argument("files", nargs="+", metavar="FILE_OR_DIR",
                         help="nav2: one params YAML; move-base: the folder or files move_base "
                         "loads (base_local_planner, costmap_common, local costmap, move_base)")
    imports.add_argument("--controller", default="FollowPath",
                         help="nav2: the controller_server plugin to read (default FollowPath)")
    imports.add_argument("--name", help="preset name (default nav2-<controller> / move-base)")
    imports.add_argument("--out", default=".", help="folder for PRESET.yaml and its robot "
                         "profile (default: here)")
    imports.add_argument("--strict", action="store_true",
                         help="refuse a file with values that cannot be mapped")
    imports.set_defaults(handler=cmd_import)

    transfer = sub.add_parser(
        "transfer", help="rank agreement (Spearman) of the planners on two benches",
        description="Rank the planners (preset, +navigator when one ran) by success on a "
        "generated-suite bench and by --score on a BARN bench; print both rankings and "
        "Spearman's rank correlation (mcdwa.experiments.transfer).")
    transfer.add_argument("generated", help="a bench --out folder or its episodes.csv")
    transfer.add_argument("real", help="a bench --protocol barn --out folder or its CSV")
    transfer.add_argument("--score", choices=("success", "barn_metric"), default="success",
                          help="what ranks the planners on the BARN bench (default success)")
    transfer.set_defaults(handler=cmd_transfer)

    export = sub.add_parser("export", help="a preset on a robot -> Nav2 or move_base params")
    export.add_argument("format", choices=("nav2", "move-base"))
    export.add_argument("planner", metavar="PRESET", help="preset name or preset YAML file")
    add_robot_argument(export, "robot profile whose limits and size are exported (default: "
                       "the preset's, else table-i)")
    export.add_argument("--controller", default="FollowPath", help="nav2: the controller name")
    export.add_argument("--distro", default="humble",
                        choices=("humble", "jazzy", "kilted", "rolling"),
                        help="nav2: the ROS 2 distribution whose key names are written "
                        "(rolling: the release after Kilted, MPPI's motion model as a plugin)")
    export.add_argument("--out", help="nav2: a YAML file (default stdout); move-base: a folder "
                        "(default stdout, one document per file)")
    export.add_argument("--into", metavar="BRINGUP_YAML_OR_DIR",
                        help="nav2: write your bringup params file with the export merged in "
                        "(the exported keys replace the file's, the rest is kept; a controller "
                        "of another plugin is replaced whole); move-base: your params folder, "
                        "its files merged the same way into --out DIR")
    export.add_argument("--strict", action="store_true",
                        help="refuse a preset with values the target has no key for")
    export.set_defaults(handler=cmd_export)


def run_parsed(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command, turning known errors into exit code 2."""
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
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
