"""The one parameter space: what a settable key is, its check, its value, and applying it.

Every surface that takes ``key = value`` pairs (``mcdwa run/bench --set``, the REST
``params`` of ``/step``, ``/simulate`` and ``/sessions``, the viewer's sliders,
``mcdwa tune``'s dimensions, a preset file's ``params`` and a robot profile) routes its
keys through :data:`PARAMETERS`, so a key means the same everywhere and an unknown key
gets one message everywhere (:func:`unknown_key_message`, with the close matches).

A key is one of four kinds, each a small frozen object (:meth:`ParameterSpace.resolve`):

- :class:`FieldKey`: a :class:`~mcdwa.dwa.params.Params` field (``v_max``);
- :class:`WeightKey`: a registered term's key, meaning its weight (``path_adherence``);
- :class:`OptionKey`: ``"<term>.<option>"``, one option of a registered term
  (``goal_attraction.alpha``);
- :class:`WeightsKey`: ``weights``, a mapping of term key -> weight;
- :class:`SpreadOptionKey`: a core-v2 parameter that is now a term option
  (``goal_source``, ``path_heading``): it sets that option on every term of the planner
  that has it (:data:`MOVED_TO_TERM_OPTIONS`).

The space reads :data:`mcdwa.dwa.registry.TERMS` and the Params fields at each call, so
a term registered at any time (entry point, ``register_term``) resolves with no edit.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Union

from mcdwa.dwa.params import ParameterError, Params, check_weight, coerce, field_specs
from mcdwa.dwa.registry import TERMS, Option, Term, split_option_key, weight_specs

if TYPE_CHECKING:
    from mcdwa.dwa.planners import Planner
    from mcdwa.dwa.presets import TermUse

__all__ = ["MOVED_TO_TERM_OPTIONS", "PARAMETERS", "WEIGHTS_KEY", "FieldKey", "OptionKey",
           "ParameterKey", "ParameterSpace", "SpreadOptionKey", "WeightKey", "WeightsKey",
           "spread_option", "unknown_key_message"]

WEIGHTS_KEY = "weights"  # the key whose value is a mapping term -> weight
CLOSE_MATCHES = 3  # how many close matches an unknown key's message lists
#: Parameters of core v2 that are term options since core v3. A preset file's
#: ``params`` or an override that still names one sets that option on every term of the
#: planner that has it (terms whose preset entry sets it themselves keep theirs).
MOVED_TO_TERM_OPTIONS = ("goal_source", "path_heading")


@dataclass(frozen=True)
class FieldKey:
    """A :class:`Params` field.

    Attributes
    ----------
    key : str
        The field name, as written (``v_max``).
    spec : mapping
        {kind, default, min, max, choices, unit, group, help} (:func:`field_specs`).
    """

    key: str
    spec: Mapping[str, Any]


@dataclass(frozen=True)
class WeightKey:
    """The weight of a registered term; ``key`` is the term key."""

    key: str
    term: Term

    @property
    def spec(self) -> dict[str, Any]:
        return weight_specs()[self.term.key]


@dataclass(frozen=True)
class OptionKey:
    """One option of a registered term; ``key`` is ``"<term>.<option>"``."""

    key: str
    term: Term
    option: Option

    @property
    def spec(self) -> dict[str, Any]:
        return {"default": self.option.default, **self.option.meta, "group": "term",
                "term": self.term.key}


@dataclass(frozen=True)
class WeightsKey:
    """``weights``: a mapping of term key -> weight (every weight of it checked)."""

    key: str = WEIGHTS_KEY


@dataclass(frozen=True)
class SpreadOptionKey:
    """A core-v2 parameter that is an option now: ``option`` of every term that has it."""

    key: str
    option: Option

    @property
    def spec(self) -> dict[str, Any]:
        return {"default": self.option.default, **self.option.meta, "group": "path"}


ParameterKey = Union[FieldKey, WeightKey, OptionKey, WeightsKey, SpreadOptionKey]  # noqa: UP007


def spread_option(uses: Sequence[TermUse], name: str, value: Any, *,
                  skip: Collection[tuple[str, str]] = ()) -> list[TermUse]:
    """``uses`` with option ``name`` set to ``value`` (checked) on every term that has it,
    except the (term, option) pairs in ``skip``."""
    from mcdwa.dwa.presets import TermUse

    out = []
    for use in uses:
        term = TERMS[use.term]
        if any(o.name == name for o in term.options) and (use.term, name) not in skip:
            options = term.check_options({**use.options, name: value})
            use = TermUse(use.term, use.weight, MappingProxyType(options))
        out.append(use)
    return out


class ParameterSpace:
    """Resolve, check, read and apply parameter keys (fields, weights, options, ``weights``).

    Parameters
    ----------
    terms : mapping of str -> Term, optional
        The term registry to read (default the live :data:`mcdwa.dwa.registry.TERMS`).
    """

    def __init__(self, terms: Mapping[str, Term] = TERMS) -> None:
        self._terms = terms

    # ------------------------------------------------------------ what a key is
    def known_keys(self) -> list[str]:
        """Every key this space resolves: fields, term weights, ``<term>.<option>``,
        ``weights``."""
        keys = list(field_specs())
        keys.extend(self._terms)
        keys.extend(f"{term.key}.{option.name}" for term in self._terms.values()
                    for option in term.options)
        keys.append(WEIGHTS_KEY)
        keys.extend(key for key in MOVED_TO_TERM_OPTIONS if self._spread(key) is not None)
        return keys

    def _spread(self, key: str) -> SpreadOptionKey | None:
        for term in self._terms.values():
            for option in term.options:
                if option.name == key:
                    return SpreadOptionKey(key, option)
        return None

    def resolve(self, key: Any) -> ParameterKey:
        """What ``key`` names.

        Returns
        -------
        FieldKey, WeightKey, OptionKey or WeightsKey

        Raises
        ------
        ParameterError
            An unknown key, with :func:`unknown_key_message`'s message.
        """
        if not isinstance(key, str):
            raise ParameterError(self.unknown_message(key))
        if key == WEIGHTS_KEY:
            return WeightsKey()
        specs = field_specs()
        if key in specs:
            return FieldKey(key, MappingProxyType(specs[key]))
        if key in self._terms:
            return WeightKey(key, self._terms[key])
        parts = split_option_key(key)
        if parts is not None and parts[0] in self._terms:
            term = self._terms[parts[0]]
            for option in term.options:
                if option.name == parts[1]:
                    return OptionKey(key, term, option)
        if key in MOVED_TO_TERM_OPTIONS and (spread := self._spread(key)) is not None:
            return spread
        raise ParameterError(self.unknown_message(key))

    def unknown_message(self, key: Any) -> str:
        """The one message of an unknown key (see :func:`unknown_key_message`)."""
        return unknown_key_message(key, self.known_keys(), self._terms)

    # ---------------------------------------------------------------- checks
    def validate(self, key: Any, value: Any) -> Any:
        """``value`` checked and converted for ``key`` alone (cross-field checks such as
        v_min <= v_max happen in :meth:`apply`).

        Returns
        -------
        The value as the key's type (a float weight, an int field, a dict for ``weights``).

        Raises
        ------
        ParameterError
            Unknown key, or a value outside its range (the message names the key).
        """
        return self._check(self.resolve(key), value)

    def _check(self, resolved: ParameterKey, value: Any) -> Any:
        if isinstance(resolved, FieldKey):
            return coerce(resolved.key, value, resolved.spec)
        if isinstance(resolved, WeightKey):
            return check_weight(resolved.key, value)
        if isinstance(resolved, OptionKey | SpreadOptionKey):
            return resolved.option.check(resolved.key, value)
        return self._weights_mapping(value)

    def _weights_mapping(self, value: Any) -> dict[str, float]:
        if not isinstance(value, Mapping):
            raise ParameterError(f"{WEIGHTS_KEY} must be a mapping of term key -> weight, "
                                 f"got {value!r}")
        out = {}
        for term, weight in value.items():
            resolved = self.resolve(term)
            if not isinstance(resolved, WeightKey):
                raise ParameterError(f"{WEIGHTS_KEY}: {term!r} is not a score term key; "
                                     f"known: {', '.join(self._terms)}")
            out[resolved.key] = check_weight(resolved.key, weight)
        return out

    # --------------------------------------------------------------- planners
    def get(self, planner: Planner, key: str) -> Any:
        """The current value of ``key`` in ``planner``: a field's value, a weight (0 when
        the planner does not use the term), an option (its default when unused), or the
        ``weights`` mapping."""
        resolved = self.resolve(key)
        if isinstance(resolved, FieldKey):
            return getattr(planner.params, resolved.key)
        if isinstance(resolved, WeightKey):
            return planner.weights.get(resolved.key, 0.0)
        if isinstance(resolved, OptionKey):
            for use in planner.terms:
                if use.term == resolved.term.key:
                    return use.options.get(resolved.option.name, resolved.option.default)
            return resolved.option.default
        if isinstance(resolved, SpreadOptionKey):  # the first term of the planner with it
            for use in planner.terms:
                if resolved.key in use.options:
                    return use.options[resolved.key]
            return resolved.option.default
        return dict(planner.weights)

    def apply(self, planner: Planner, values: Mapping[str, Any]) -> Planner:
        """A copy of ``planner`` with ``values`` (key -> value) applied and validated.

        A field changes the parameters; a weight sets that term's weight (a term the
        planner does not use yet is added with its default options); an option sets it
        (a term not used yet is added with weight 0, which changes no decision); ``weights``
        sets several weights. The result is validated as a whole (``v_min <= v_max`` ...).

        Raises
        ------
        ParameterError
            The first unknown key or bad value (named); the planner is not changed.
        """
        from mcdwa.dwa.presets import TermUse

        fields: dict[str, Any] = {}
        weights: dict[str, float] = {}
        options: dict[str, dict[str, Any]] = {}
        spread: dict[str, Any] = {}
        for key, value in values.items():
            resolved = self.resolve(key)
            checked = self._check(resolved, value)
            if isinstance(resolved, FieldKey):
                fields[resolved.key] = checked
            elif isinstance(resolved, WeightKey):
                weights[resolved.key] = checked
            elif isinstance(resolved, OptionKey):
                options.setdefault(resolved.term.key, {})[resolved.option.name] = checked
            elif isinstance(resolved, SpreadOptionKey):
                spread[resolved.key] = checked
            else:
                weights.update(checked)
        params = planner.params.replace(**fields) if fields else planner.params
        uses = {use.term: use for use in planner.terms}
        for key, weight in weights.items():
            if key in uses:
                uses[key] = TermUse(key, weight, uses[key].options)
            else:
                uses[key] = TermUse(key, weight,
                                    MappingProxyType(self._terms[key].default_options()))
        for key, changed in options.items():
            term = self._terms[key]
            if key not in uses:
                uses[key] = TermUse(key, 0.0, MappingProxyType(term.default_options()))
            merged = term.check_options({**uses[key].options, **changed})
            uses[key] = TermUse(key, uses[key].weight, MappingProxyType(merged))
        terms = list(uses.values())
        for key, value in spread.items():
            terms = spread_option(terms, key, value)
        return dataclasses.replace(planner, params=params, terms=tuple(terms))

    def apply_params(self, params: Params, values: Mapping[str, Any], *,
                     what: str = "") -> Params:
        """``params`` with the field ``values`` applied (a preset's ``params``).

        A weight, option or ``weights`` key raises ParameterError saying it belongs in the
        preset's terms (``what`` names the caller, e.g. ``"params"``).
        """
        where = f"{what}: " if what else ""
        fields = {}
        for key, value in values.items():
            resolved = self.resolve(key)
            if not isinstance(resolved, FieldKey):
                raise ParameterError(f"{where}{key!r} is a term weight or option, not a "
                                     "parameter field; put it in the preset's terms")
            fields[key] = self._check(resolved, value)
        return params.replace(**fields)


def unknown_key_message(key: Any, known: Iterable[str],
                        terms: Mapping[str, Term] = TERMS) -> str:
    """The message every surface gives for an unknown parameter key.

    ``unknown parameter 'KEY'`` then, for ``<term>.<option>`` of a known term, its options;
    else the close matches among ``known`` (:func:`difflib.get_close_matches`); then what a
    key may be.
    """
    text = f"unknown parameter {key!r}"
    known = list(known)
    hint = ("a key is a parameter field, a score term (its weight), <term>.<option> or "
            f"{WEIGHTS_KEY} (GET /planners and mcdwa.parameter_specs() list them)")
    if not isinstance(key, str):
        return f"{text}; {hint}"
    parts = split_option_key(key)
    if parts is not None and parts[0] in terms:
        names = [option.name for option in terms[parts[0]].options]
        close = difflib.get_close_matches(parts[1], names, n=CLOSE_MATCHES)
        maybe = f"; did you mean {', '.join(f'{parts[0]}.{c}' for c in close)}?" if close else ""
        return (f"{text}: term {parts[0]} has no option {parts[1]!r} (its options: "
                f"{', '.join(names) or 'none'}){maybe}")
    close = difflib.get_close_matches(key, known, n=CLOSE_MATCHES)
    if close:
        return f"{text}; did you mean {' or '.join(close)}? A {hint[2:]}"
    return f"{text}; {hint}"


#: The parameter space over the live term registry (stateless: it reads the registry).
PARAMETERS = ParameterSpace()
