"""``mcdwa tune``: search a planner's weights and tunable options over a map suite (Optuna).

A trial is one batch of bench episodes (the planner with the trial's parameters on every
map and seed), run on the bench executor (local process pool or Ray). The search is
Optuna's TPE sampler, seeded, so the same command gives the same trials. The study lives
in ``<out>/study.db`` (Optuna's SQLite storage): an interrupted run keeps every finished
trial and ``--resume`` continues it.

Objective: signed summary metrics in priority order, ``"success,-TS"`` by default
(success rate first, then mean TS over the successes; collisions are failures). One
metric is a single-objective study; several are a multi-objective one (Optuna's
Pareto front), and the best trial is the lexicographic best of the front.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from mcdwa.dwa.params import WEIGHT_RANGE as ALLOWED_WEIGHTS
from mcdwa.dwa.params import ParameterError, check_weight
from mcdwa.dwa.planners import Planner, make_planner
from mcdwa.dwa.presets import save_preset
from mcdwa.dwa.registry import TERMS
from mcdwa.experiments.aggregate import aggregate
from mcdwa.experiments.bench import make_tasks, run_tasks

WEIGHT_RANGE = (0.01, 10.0)  # default search range of a weight, log-uniform
RATE_METRICS = {"success": "success_rate", "collision": "collision_rate",
                "stuck": "stuck_rate", "timeout": "timeout_rate"}
STUDY_NAME = "mcdwa-tune"


class TuneError(ValueError):
    """A bad tuning request (space, objective, resume); the message names the key."""


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: a term weight (``key`` = term) or an option (``term.option``)."""

    key: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"low": self.low, "high": self.high, "log": self.log, "integer": self.integer}


# ----------------------------------------------------------------------------- space
def default_space(planner: Planner) -> list[Dimension]:
    """Every weight of the planner's terms, log-uniform in :data:`WEIGHT_RANGE` (widened
    to a decade either side of a preset weight outside it, such as DWB's scales of 24-32),
    and every numeric option its terms mark tunable, over the option's range (log-uniform
    when the range is positive and spans two decades or more)."""
    space = []
    for use in planner.terms:
        low, high = WEIGHT_RANGE
        if 0 < use.weight < low:
            low = use.weight / 10.0
        if use.weight > high:
            high = min(use.weight * 10.0, ALLOWED_WEIGHTS[1])
        space.append(Dimension(use.term, low, high, log=True))
    for use in planner.terms:
        for option in TERMS[use.term].options:
            if option.tunable and option.kind in ("float", "int"):
                space.append(_option_dimension(f"{use.term}.{option.name}", option.min,
                                               option.max, integer=option.kind == "int"))
    return space


def _option_dimension(key: str, low: float, high: float, *, integer: bool = False,
                      log: bool | None = None) -> Dimension:
    if log is None:
        log = low > 0 and high / low >= 100.0
    return Dimension(key, float(low), float(high), log=bool(log), integer=integer)


def load_space(path: str | Path, planner: Planner) -> list[Dimension]:
    """The default space changed by a YAML file.

    ``dimensions: {key: {low, high, log}}`` narrows or widens (or adds) a dimension;
    ``fixed: [key, ...]`` drops one; ``only: true`` keeps just the listed dimensions.
    Keys are a term of the planner (its weight) or ``term.option`` (a numeric option).

    Raises
    ------
    TuneError
        Unknown keys, terms the planner does not use, non-numeric options, empty or
        inverted ranges (the message names the file and the key).
    """
    source = Path(path)
    try:
        doc = yaml.safe_load(source.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as error:
        raise TuneError(f"--space {source}: {error}") from None
    if not isinstance(doc, dict) or set(doc) - {"dimensions", "fixed", "only"}:
        raise TuneError(f"--space {source}: expected the keys dimensions, fixed, only")
    space = {} if doc.get("only") else {d.key: d for d in default_space(planner)}
    for key in doc.get("fixed") or []:
        _check_key(source, planner, str(key))
        space.pop(str(key), None)
    for key, spec in (doc.get("dimensions") or {}).items():
        space[str(key)] = _parse_dimension(source, planner, str(key), spec)
    if not space:
        raise TuneError(f"--space {source}: no dimension left to search")
    return list(space.values())


def _check_key(source: Path, planner: Planner, key: str):
    """The Option of ``term.option`` (None for a weight), after checking the key."""
    term, _, option_name = key.partition(".")
    used = [use.term for use in planner.terms]
    if term not in TERMS:
        raise TuneError(f"--space {source}: {key}: unknown score term {term!r}")
    if term not in used:
        raise TuneError(f"--space {source}: {key}: planner {planner.name!r} does not use "
                        f"term {term!r}; its terms: {', '.join(used)}")
    if not option_name:
        return None
    options = {option.name: option for option in TERMS[term].options}
    if option_name not in options:
        raise TuneError(f"--space {source}: {key}: term {term!r} has no option "
                        f"{option_name!r}; its options: {', '.join(options) or '(none)'}")
    option = options[option_name]
    if option.kind not in ("float", "int"):
        raise TuneError(f"--space {source}: {key} is a {option.kind} option, not a number")
    return option


def _parse_dimension(source: Path, planner: Planner, key: str, spec: Any) -> Dimension:
    option = _check_key(source, planner, key)
    if isinstance(spec, (list, tuple)) and len(spec) == 2:
        spec = {"low": spec[0], "high": spec[1]}
    if not isinstance(spec, dict) or not {"low", "high"} <= set(spec):
        raise TuneError(f"--space {source}: {key}: expected {{low, high[, log]}} or [low, high]")
    try:
        low, high = float(spec["low"]), float(spec["high"])
    except (TypeError, ValueError):
        raise TuneError(f"--space {source}: {key}: low and high must be numbers") from None
    allowed = (0.0, 100.0) if option is None else (option.min, option.max)
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise TuneError(f"--space {source}: {key}: empty or inverted range [{low}, {high}]")
    if low < allowed[0] or high > allowed[1]:
        raise TuneError(f"--space {source}: {key}: [{low}, {high}] leaves the allowed range "
                        f"[{allowed[0]}, {allowed[1]}]")
    log = bool(spec.get("log", False))
    if log and low <= 0:
        raise TuneError(f"--space {source}: {key}: a log range needs low > 0, got {low}")
    return _option_dimension(key, low, high, log=log,
                             integer=option is not None and option.kind == "int")


# ------------------------------------------------------------------------- objective
@dataclass(frozen=True)
class Objective:
    """Signed metrics in priority order: ``(("success", 1), ("TS", -1))``."""

    metrics: tuple[tuple[str, int], ...]

    @classmethod
    def parse(cls, text: str) -> Objective:
        metrics = []
        for part in (p.strip() for p in text.split(",")):
            sign = -1 if part.startswith("-") else 1
            name = part.lstrip("+-")
            if name not in RATE_METRICS and name not in METRICS:
                known = ", ".join([*RATE_METRICS, *METRICS])
                raise TuneError(f"--objective: unknown metric {name!r}; known: {known}")
            metrics.append((name, sign))
        if not metrics or len({m for m, _ in metrics}) != len(metrics):
            raise TuneError(f"--objective {text!r}: list each metric once")
        return cls(tuple(metrics))

    @property
    def directions(self) -> list[str]:
        return ["maximize" if sign > 0 else "minimize" for _, sign in self.metrics]

    def values(self, summary: dict[str, Any], max_steps: int) -> list[float]:
        """The trial's metric values; a mean over no success counts as the worst value."""
        out = []
        for name, sign in self.metrics:
            value = (summary[RATE_METRICS[name]] if name in RATE_METRICS
                     else summary["successful"].get(name))
            if value is None:
                value = _worst(name, sign, max_steps)
            out.append(float(value))
        return out

    def key(self, values: Sequence[float]) -> tuple[float, ...]:
        """Sort key, larger is better: lexicographic in the priority order."""
        return tuple(sign * value for (_, sign), value in zip(self.metrics, values, strict=True))


METRICS = ("MSD", "PL", "PC", "TS", "jerk_linear", "jerk_angular")


def _worst(name: str, sign: int, max_steps: int) -> float:
    if name == "TS":
        return float(max_steps)
    return -math.inf if sign > 0 else math.inf


# ------------------------------------------------------------------------------ study
@dataclass
class TuneRequest:
    planner: str
    maps: list[Path]
    seeds: tuple[int, ...]
    trials: int
    objective: Objective
    space: list[Dimension]
    out: Path
    seed: int = 0
    max_steps: int = 500
    executor: str = "local"
    workers: int | None = None
    address: str | None = None
    resume: bool = False

    def identity(self) -> dict[str, Any]:
        """What a resumed study must share with the stored one."""
        return {"planner": self.planner, "objective": [list(m) for m in self.objective.metrics],
                "space": {d.key: d.to_dict() for d in self.space},
                "maps": [p.name for p in self.maps], "seeds": list(self.seeds),
                "max_steps": self.max_steps, "seed": self.seed}


def check_request(request: TuneRequest) -> None:
    if request.trials < 1:
        raise TuneError(f"--trials must be >= 1, got {request.trials}")
    for dimension in request.space:
        if dimension.key in TERMS:
            check_weight(dimension.key, dimension.low)
            check_weight(dimension.key, dimension.high)


def open_study(request: TuneRequest):
    """Create the study in ``<out>/study.db`` or, with ``resume``, load and check it."""
    import optuna

    request.out.mkdir(parents=True, exist_ok=True)
    database = request.out / "study.db"
    storage = f"sqlite:///{database}"
    identity = request.identity()
    if database.exists() and not request.resume:
        raise TuneError(f"{database} exists: add --resume to continue it, or choose another "
                        "--out")
    if request.resume and not database.exists():
        raise TuneError(f"--resume: no study in {request.out}")
    sampler = optuna.samplers.TPESampler(seed=request.seed)
    if request.resume:
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage, sampler=sampler)
        stored = study.user_attrs.get("identity", {})
        changed = {key: (stored.get(key), value) for key, value in identity.items()
                   if stored.get(key) != value}
        if changed:
            lines = "; ".join(f"{key}: stored {old!r}, now {new!r}"
                              for key, (old, new) in changed.items())
            raise TuneError(f"--resume: the request differs from the stored study ({lines})")
        return study
    study = optuna.create_study(study_name=STUDY_NAME, storage=storage, sampler=sampler,
                                directions=request.objective.directions)
    study.set_user_attr("identity", identity)
    base = make_planner(request.planner)
    defaults = {d.key: _current_value(base, d.key) for d in request.space}
    study.enqueue_trial({k: v for k, v in defaults.items() if v is not None},
                        user_attrs={"default": True})  # trial 0: the untuned preset
    return study


def _current_value(planner: Planner, key: str) -> float | None:
    value = planner.value(key) if "." in key else planner.weights.get(key)
    return None if value is None else float(value)


def suggest(trial, space: Sequence[Dimension]) -> dict[str, float]:
    """The trial's parameter values, ``key -> value``."""
    values = {}
    for d in space:
        if d.integer:
            values[d.key] = trial.suggest_int(d.key, int(d.low), int(d.high), log=d.log)
        else:
            values[d.key] = trial.suggest_float(d.key, d.low, d.high, log=d.log)
    return values


def evaluate_planner(planner: str, overrides: dict[str, Any], request: TuneRequest) -> dict:
    """One batch of bench episodes; the planner's aggregate summary row."""
    tasks = make_tasks(request.maps, (planner,), request.seeds, overrides=overrides,
                       max_steps=request.max_steps)
    result = run_tasks(tasks, executor=request.executor, workers=request.workers,
                       address=request.address)
    return aggregate(result.rows, [planner])[planner]


Progress = Callable[[int, int, str], None]  # (trials done, trials wanted, best so far)


def run_study(request: TuneRequest, *, progress: Progress | None = None):
    """Run trials until ``request.trials`` are complete. Returns the Optuna study.

    A KeyboardInterrupt stops after the running trial is marked failed; the finished ones
    stay in the study (and in its files, written by :func:`write_outputs`)."""
    import optuna

    check_request(request)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(request)

    def objective(trial):
        values = request.objective.values(
            evaluate_planner(request.planner, suggest(trial, request.space), request),
            request.max_steps)
        return values[0] if len(values) == 1 else values

    def callback(study, trial):
        if progress is not None:
            best = best_trial(study, request.objective)
            text = "" if best is None else describe(request.objective, best.values)
            progress(_complete(study), request.trials, text)

    remaining = request.trials - _complete(study)
    if remaining > 0:
        study.optimize(objective, n_trials=remaining, callbacks=[callback],
                       catch=(ParameterError,))
    return study


def _done(study) -> list:
    """The study's complete trials."""
    import optuna

    return [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]


def _complete(study) -> int:
    return len(_done(study))


def best_trial(study, objective: Objective):
    """The lexicographic best complete trial (None before any)."""
    done = _done(study)
    if not done:
        return None
    return max(done, key=lambda t: (objective.key(t.values), -t.number))


def describe(objective: Objective, values: Sequence[float]) -> str:
    return ", ".join(f"{name} {value:.4g}" for (name, _), value in zip(objective.metrics, values,
                                                                      strict=True))


def write_outputs(study, request: TuneRequest) -> dict[str, Path]:
    """``best.yaml`` (a preset file), ``trials.csv`` (one row per trial)."""
    import optuna

    best = best_trial(study, request.objective)
    files: dict[str, Path] = {}
    if best is not None:
        base = make_planner(request.planner)
        preset = base.with_params(**best.params).to_preset(
            name=f"{base.name}-tuned",
            description=f"{base.description} [tuned by mcdwa tune: trial {best.number}, "
                        f"{describe(request.objective, best.values)} on "
                        f"{len(request.maps)} maps x {len(request.seeds)} seeds]")
        files["best"] = save_preset(preset, request.out / "best.yaml")
    keys = [d.key for d in request.space]
    metrics = [name for name, _ in request.objective.metrics]
    pareto = {t.number for t in study.best_trials} if len(metrics) > 1 else set()
    path = request.out / "trials.csv"
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["trial", "state", "default", "pareto", *keys, *metrics])
        for t in study.trials:
            values = t.values if t.state == optuna.trial.TrialState.COMPLETE else None
            writer.writerow([t.number, t.state.name, bool(t.user_attrs.get("default")),
                             t.number in pareto, *(t.params.get(k, "") for k in keys),
                             *(values if values is not None else [""] * len(metrics))])
    files["trials"] = path
    return files


def write_report(study, request: TuneRequest, *, episodes_per_second: float | None) -> Path:
    """``report.md`` with PNG plots: optimisation history, parameter importances, default
    vs tuned on the tuning maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna

    done = _done(study)
    best = best_trial(study, request.objective)
    default = next((t for t in done if t.user_attrs.get("default")), None)
    primary, sign = request.objective.metrics[0]
    figure, axis = plt.subplots(figsize=(6, 3.5))
    numbers = [t.number for t in done]
    values = [t.values[0] for t in done]
    running = [max(values[:i + 1]) if sign > 0 else min(values[:i + 1])
               for i in range(len(values))]
    axis.plot(numbers, values, "o", ms=3, label="trial")
    axis.plot(numbers, running, "-", label="best so far")
    axis.set_xlabel("trial")
    axis.set_ylabel(primary)
    axis.legend()
    figure.tight_layout()
    figure.savefig(request.out / "history.png", dpi=100)
    plt.close(figure)
    lines = [f"# mcdwa tune: {request.planner}", "",
             f"{len(done)} complete trials of {len(study.trials)}; {len(request.maps)} maps x "
             f"{len(request.seeds)} seeds per trial; objective "
             f"{', '.join(('-' if s < 0 else '') + m for m, s in request.objective.metrics)} "
             "(priority order); TPE sampler seed "
             f"{request.seed}.", ""]
    if episodes_per_second is not None:
        lines += [f"Throughput: {episodes_per_second:.2f} episodes/s "
                  f"({request.executor} executor).", ""]
    lines += ["![optimisation history](history.png)", ""]
    try:  # Optuna's default evaluator, PED-ANOVA (fANOVA would need scikit-learn); it
        # ranks what leads to low targets, so a maximised metric is negated
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            importances = optuna.importance.get_param_importances(
                study, target=lambda t: -sign * t.values[0])
    except (RuntimeError, ValueError) as error:  # too few trials
        lines += [f"Parameter importances: not available ({error}).", ""]
    else:
        figure, axis = plt.subplots(figsize=(6, 0.4 * len(importances) + 1))
        axis.barh(list(importances), list(importances.values()))
        axis.set_xlabel(f"importance for {primary} (PED-ANOVA)")
        figure.tight_layout()
        figure.savefig(request.out / "importances.png", dpi=100)
        plt.close(figure)
        lines += ["![parameter importances](importances.png)", ""]
    if best is not None:
        header = [name for name, _ in request.objective.metrics]
        lines += ["| | trial | " + " | ".join(header) + " |",
                  "| --- | ---: |" + " ---: |" * len(header)]
        for label, trial in (("default", default), ("tuned", best)):
            if trial is not None:
                lines.append(f"| {label} | {trial.number} | "
                             + " | ".join(f"{v:.4g}" for v in trial.values) + " |")
        lines += ["", "Tuned parameters:", ""]
        lines += [f"- `{key}`: {value:.4g}" for key, value in best.params.items()]
    path = request.out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
