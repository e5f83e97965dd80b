"""The open term registry: score terms (critics) as plugins that own their options.

A :class:`Term` is the registry record: key, implementation, unit, description,
source, default weight, the smallest span its min-max normalisation may use, and
its own option specs. Nav2's critics work the same way: each plugin owns its
parameters, and a controller is a list of critics with scales (here: a
:class:`mcdwa.dwa.presets.Preset`).

The implementation has Nav2 DWB's lifecycle (``TrajectoryCritic``: initialize,
prepare, scoreTrajectory, debrief, reset), scoring the whole batch at once as
Nav2 MPPI's critics do (:class:`TermProtocol`)::

    configure(options)        once, with the planner's checked options
    prepare(cycle)            each cycle, before any candidate is scored
    score(rollouts, cycle)    -> (K,) raw values, higher is better
    debrief(decision)         after the command was executed (state across cycles)
    reset()                   a new episode or goal

One instance per planner controller (:class:`mcdwa.dwa.planners.Controller`), so a
term may keep state across cycles (DWB's Oscillation critic). A plain function
``(rollouts, ctx) -> (K,)`` is still a term: :class:`FunctionTerm` adapts it, and
``ctx`` is the cycle with that term's ``options``. A term may also impose a hard
constraint of its own with a ``margin(rollouts, cycle) -> (K,)`` method (>= 0 where
satisfied; DWB critics reject trajectories by throwing).

- :func:`register_term` adds one; third-party packages can also register
  through the entry point group ``mcdwa.terms`` (:func:`load_plugins`, run
  once when :mod:`mcdwa` is imported). An entry point names a :class:`Term`,
  an iterable of terms, or a callable returning either.
- A registered term appears with no other edit in ``mcdwa run --set KEY=…``,
  the REST ``/planners`` listing and ``params``, the viewer's sliders and
  colour-by list, and the bench CSV columns, because all of them read
  :data:`TERMS` and :func:`parameter_specs`.

A term option is addressed as ``"<term key>.<option>"`` (``goal_attraction.alpha``)
wherever a parameter name is taken.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from mcdwa.dwa.params import WEIGHT_RANGE, ParameterError, Params, check_weight, coerce, field_specs

if TYPE_CHECKING:
    from mcdwa.dwa.evaluate import Cycle, Decision

KEY_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")  # one snake_case key per term
ENTRY_POINT_GROUP = "mcdwa.terms"
CONSTRAINT_ENTRY_POINT_GROUP = "mcdwa.constraints"


@dataclass(frozen=True)
class Option:
    """One option of a term: its name, default and range (or choices), unit and help.

    ``kind`` is ``"float"``, ``"int"``, ``"choice"`` or ``"bool"``; ``tunable``
    marks numeric options that an automatic tuner may search.
    """

    name: str
    default: Any
    kind: str = "float"
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    unit: str = ""
    help: str = ""
    tunable: bool = False

    @property
    def meta(self) -> dict[str, Any]:
        """The spec in the form the parameter checks and the surfaces read."""
        meta: dict[str, Any] = {"kind": self.kind, "unit": self.unit, "help": self.help}
        if self.kind in ("float", "int"):
            meta.update(min=self.min, max=self.max, tunable=self.tunable)
        if self.kind == "choice":
            meta["choices"] = tuple(self.choices)
        return meta

    def check(self, label: str, value: Any) -> Any:
        """``value`` as this option's type; ParameterError naming ``label`` and the range."""
        return coerce(label, value, self.meta)


TermFunction = Callable[[np.ndarray, "Cycle"], np.ndarray]


@runtime_checkable
class TermProtocol(Protocol):
    """What a planner calls on a term, in this order (DWB's TrajectoryCritic, batched)."""

    def configure(self, options: Mapping[str, Any]) -> None: ...
    def prepare(self, cycle: Cycle) -> None: ...
    def score(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray: ...
    def debrief(self, decision: Decision) -> None: ...
    def reset(self) -> None: ...


class BaseTerm:
    """A term with the lifecycle's defaults: subclass it and write :meth:`score`.

    ``self.options`` holds the checked options after :meth:`configure`. Define
    ``margin(self, rollouts, cycle) -> (K,)`` as well to reject candidates (the planner
    attributes a negative margin to the term's key, as it does for a constraint).
    """

    options: Mapping[str, Any] = MappingProxyType({})

    def configure(self, options: Mapping[str, Any]) -> None:
        self.options = options

    def prepare(self, cycle: Cycle) -> None:
        """Work done once per cycle before scoring (default: nothing)."""

    def score(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__}.score")

    def debrief(self, decision: Decision) -> None:
        """Told the executed decision (default: nothing)."""

    def reset(self) -> None:
        """Forget what earlier cycles taught (default: nothing)."""

    def state(self) -> dict[str, Any]:
        """What earlier cycles taught, as JSON-able data (a REST session kept in a shared
        store carries it between worker processes; default: nothing)."""
        return {}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take back what :meth:`state` gave (default: nothing to take)."""


class FunctionTerm(BaseTerm):
    """A one-function term ``(rollouts, ctx) -> (K,)``: stateless, ``ctx.options`` its own."""

    def __init__(self, function: TermFunction) -> None:
        self.function = function

    def score(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        return self.function(rollouts, cycle.for_term(self.options))


@dataclass(frozen=True)
class Term:
    """A score term (critic): raw values where higher is better, one per candidate.

    Parameters
    ----------
    key : str
        snake_case name, used for the weight, the GUI label, the JSON key and the CSV column.
    function : callable(rollouts, ctx) -> ndarray of shape (K,), or a BaseTerm subclass
        A function of ``rollouts`` (K, N+1, 5) reading its options from ``ctx.options``
        (wrapped in :class:`FunctionTerm`), or a class with the :class:`TermProtocol`
        lifecycle, instantiated with no arguments once per controller.
    unit : str
        Unit of the raw value.
    description : str
        One line; defaults to the first line of the function's docstring.
    source : str
        Where the formula comes from ("Eq. 7", "Fox 1997", "user").
    default_weight : float
        Weight used when a planner adds the term without giving one.
    options : tuple of Option
    span_floor : callable(params, options) -> float, optional
        Smallest span of the min-max normalisation, in the raw unit, so that a
        negligible spread is not blown up to the full [0, 1].
    """

    key: str
    function: TermFunction
    unit: str = ""
    description: str = ""
    source: str = ""
    default_weight: float = 1.0
    options: tuple[Option, ...] = ()
    span_floor: Callable[[Params, Mapping[str, Any]], float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not KEY_PATTERN.match(self.key):
            raise ParameterError(f"term key {self.key!r} must be snake_case "
                                 "(a lower-case letter, then letters, digits or _)")
        if not callable(self.function):
            raise ParameterError(f"term {self.key}: function must be callable, "
                                 f"got {type(self.function).__name__}")
        if isinstance(self.function, type) and not issubclass(self.function, TermProtocol):
            raise ParameterError(f"term {self.key}: class {self.function.__name__} lacks the "
                                 "lifecycle (configure, prepare, score, debrief, reset); "
                                 "subclass mcdwa.BaseTerm")
        check_weight(f"{self.key} (default_weight)", self.default_weight)
        names = [option.name for option in self.options]
        if len(set(names)) != len(names):
            raise ParameterError(f"term {self.key}: option names repeat: {names}")
        for option in self.options:
            option.check(f"{self.key}.{option.name} (default)", option.default)
        if not self.description:
            doc = (getattr(self.function, "__doc__", None) or "").strip()
            object.__setattr__(self, "description", doc.splitlines()[0] if doc else self.key)

    def option(self, name: str) -> Option:
        for option in self.options:
            if option.name == name:
                return option
        known = ", ".join(o.name for o in self.options) or "(none)"
        raise ParameterError(f"term {self.key} has no option {name!r}; its options: {known}")

    def default_options(self) -> dict[str, Any]:
        return {option.name: option.default for option in self.options}

    def check_options(self, options: Mapping[str, Any] | None, *,
                      where: str = "") -> dict[str, Any]:
        """Defaults updated with ``options``, each checked; errors name ``where`` and the option."""
        if options is None:
            options = {}
        if not isinstance(options, Mapping):
            raise ParameterError(f"{where}{self.key} options must be a mapping of option -> "
                                 f"value, got {options!r}")
        out = self.default_options()
        for name, value in options.items():
            out[name] = self.option(str(name)).check(f"{where}{self.key}.{name}", value)
        return out

    def floor(self, params: Params, options: Mapping[str, Any]) -> float:
        return float(self.span_floor(params, options)) if self.span_floor is not None else 0.0

    def create(self, options: Mapping[str, Any] | None = None, *,
               checked: bool = False) -> TermProtocol:
        """A new configured instance: the class's, or the function's adapter.

        ``checked=True``: ``options`` is already a read-only mapping that
        :meth:`check_options` returned, passed on as it is.
        """
        instance = (self.function() if isinstance(self.function, type)
                    else FunctionTerm(self.function))
        instance.configure(options if checked
                           else MappingProxyType(self.check_options(options)))
        return instance

    def checked(self, values: Any, count: int) -> np.ndarray:
        """Raw values as returned by a score call, checked: shape (count,), finite;
        TermError names the term otherwise."""
        return checked_batch(values, count, what=f"term {self.key}", error=TermError)

    def evaluate(self, rollouts: np.ndarray, cycle: Cycle,
                 options: Mapping[str, Any] | None = None) -> np.ndarray:
        """One stateless evaluation (a fresh instance, prepared and scored), checked."""
        instance = self.create(options)
        instance.prepare(cycle)
        return self.checked(instance.score(rollouts, cycle), rollouts.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (no function)."""
        return {"key": self.key, "unit": self.unit, "description": self.description,
                "source": self.source, "default_weight": self.default_weight,
                "options": {o.name: {"default": o.default, **o.meta} for o in self.options}}


class TermError(ValueError):
    """A term misbehaved (wrong shape, NaN, inf); the message names the term."""


def checked_batch(values: Any, count: int, *, what: str, error: type[ValueError],
                  allow_inf: bool = False) -> np.ndarray:
    """``values`` as a float array of shape (count,), one per candidate, without NaN (nor
    ±inf unless ``allow_inf``); else ``error`` whose message starts with ``what``.

    The one check of what a term's score and a constraint's margin return.
    """
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{what} returned something that is not an array of numbers: "
                    f"{exc}") from None
    if array.shape != (count,):
        raise error(f"{what} returned shape {array.shape}; expected ({count},), one "
                    "value per candidate")
    # one reduction decides for the common case: a NaN makes the sum NaN, an inf makes it
    # inf or NaN; only a sum that is not clean (an overflow too) needs the element check
    total = float(np.add.reduce(array))
    if total == total and (allow_inf or math.isfinite(total)):
        return array
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if bad.any():
        kind = "NaN" if allow_inf else "NaN or inf"
        rule = "" if allow_inf else "; a term must return finite values"
        raise error(f"{what} returned {kind} for {int(bad.sum())} of {count} candidates{rule}")
    return array


_TERMS: dict[str, Term] = {}
#: Every registered term, key -> Term, in registration order (a live read-only view).
TERMS: Mapping[str, Term] = MappingProxyType(_TERMS)


def register_term(term: Term, *, replace: bool = False) -> Term:
    """Add a term to the registry (``replace=True`` to redefine a key); returns it."""
    if not isinstance(term, Term):
        raise TypeError(f"register_term expects a mcdwa.Term, got {type(term).__name__}")
    from mcdwa.dwa.constraints import CONSTRAINTS

    if term.key in field_specs():
        raise ParameterError(f"term key {term.key!r} is already a parameter name")
    if term.key in CONSTRAINTS:
        raise ParameterError(f"term key {term.key!r} is already a constraint")
    if term.key in _TERMS and not replace and _TERMS[term.key] is not term:
        raise ParameterError(f"a term {term.key!r} is already registered "
                             f"({_TERMS[term.key].source or 'no source'}); pass replace=True")
    _TERMS[term.key] = term
    return term


def unregister_term(key: str) -> None:
    """Remove a term (for tests and interactive use); unknown keys are ignored."""
    _TERMS.pop(key, None)


def get_term(key: str) -> Term:
    """The registered term ``key``; ParameterError listing the known keys otherwise."""
    try:
        return _TERMS[key]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown score term {key!r}; known: "
                             f"{', '.join(_TERMS)}") from None


def load_plugins() -> list[str]:
    """Register what every ``mcdwa.terms`` and ``mcdwa.constraints`` entry point names;
    returns the keys added.

    An entry point names a :class:`Term` or a :class:`mcdwa.Constraint`, an iterable of
    them, or a callable returning either. A plugin that fails to load is skipped with a
    warning naming it, so one broken package cannot stop the planner from starting.
    """
    from importlib.metadata import entry_points

    from mcdwa.dwa.constraints import Constraint, register_constraint

    added = []
    for group in (ENTRY_POINT_GROUP, CONSTRAINT_ENTRY_POINT_GROUP):
        for entry in entry_points(group=group):
            try:
                loaded = entry.load()
                if callable(loaded) and not isinstance(loaded, Term):
                    loaded = loaded()
                items = [loaded] if isinstance(loaded, Term | Constraint) else list(loaded)
                for item in items:
                    if isinstance(item, Constraint):
                        register_constraint(item, replace=True)
                    else:
                        register_term(item, replace=True)
                    added.append(item.key)
            except Exception as exc:  # noqa: BLE001 - a third-party plugin may raise anything
                warnings.warn(f"mcdwa: plugin {entry.name!r} ({entry.value}) was not "
                              f"loaded: {exc}", RuntimeWarning, stacklevel=2)
    return added


def split_option_key(name: str) -> tuple[str, str] | None:
    """``"goal_attraction.alpha"`` -> ("goal_attraction", "alpha"); None if no dot."""
    term, dot, option = name.partition(".")
    return (term, option) if dot else None


def parameter_specs() -> dict[str, dict[str, Any]]:
    """Every settable name -> spec: the :class:`Params` fields, then each term's options.

    A spec is {kind, default, min, max, choices, unit, group, help}; term options
    are keyed ``"<term>.<option>"`` with group ``"term"`` and ``term`` naming it.
    """
    specs = field_specs()
    for term in _TERMS.values():
        for option in term.options:
            specs[f"{term.key}.{option.name}"] = {"default": option.default, **option.meta,
                                                  "group": "term", "term": term.key}
    return specs


def weight_specs() -> dict[str, dict[str, Any]]:
    """Term key -> weight spec {kind, default, min, max, unit, group, help, source}."""
    lo, hi = WEIGHT_RANGE
    return {key: {"kind": "float", "default": term.default_weight, "min": lo, "max": hi,
                  "unit": "", "group": "weights", "help": term.description,
                  "source": term.source, "term_unit": term.unit}
            for key, term in _TERMS.items()}

