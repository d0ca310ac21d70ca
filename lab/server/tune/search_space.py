"""The `[search]` table of an experiment file: which config values a study varies, and how.

Each entry maps a dotted key into the experiment config (``"algo.lr"``,
``"reward.weights.progress"``) to a distribution::

    [search]
    "algo.lr" = { type = "float", low = 1e-5, high = 1e-2, log = true }
    "algo.batch_size" = { type = "categorical", choices = [64, 128, 256] }
    "algo.hidden_sizes" = { type = "categorical", choices = [[64, 64], [256, 256]] }
    "reward.weights.progress" = { type = "float", low = 0.0, high = 5.0 }
    "algo.epochs" = { type = "int", low = 3, high = 20 }

Nested tables (``[search.algo.lr]`` with ``type = ...`` inside) mean the same. A declaration
that cannot work — a missing or unknown field, ``low >= high``, a log scale through zero, an
empty choice list — raises `SearchSpaceError` naming the parameter and what is allowed, before
any trial runs. Whether the key exists in the config, and whether the range fits it, is checked
against the engine's config validation by the caller (see `objective.check_space`).

Optuna's categorical distributions hold only scalars, so list-valued choices (network widths)
are handed to Optuna as their JSON text and decoded back when a trial's values are applied.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import optuna

ParamType = Literal["float", "int", "categorical"]
Scalar = bool | int | float | str

_FIELDS: dict[str, frozenset[str]] = {
    "float": frozenset({"type", "low", "high", "log", "step"}),
    "int": frozenset({"type", "low", "high", "log", "step"}),
    "categorical": frozenset({"type", "choices"}),
}

_SPEC_FIELDS = frozenset().union(*_FIELDS.values())


class SearchSpaceError(ValueError):
    """A `[search]` declaration that cannot be sampled; the message names the parameter."""


@dataclass(frozen=True)
class Param:
    """One searched value: its dotted config key and the distribution it is drawn from."""

    key: str
    type: ParamType
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Scalar | tuple[Scalar, ...], ...] = ()

    def suggest(self, trial: optuna.Trial) -> Any:
        """Draw this parameter's value for ``trial`` (decoded: list choices come back as lists)."""
        if self.type == "float":
            return trial.suggest_float(self.key, self.low, self.high, log=self.log, step=self.step)
        if self.type == "int":
            step = 1 if self.step is None else self.step
            return trial.suggest_int(self.key, self.low, self.high, log=self.log, step=step)
        return self.decode(trial.suggest_categorical(self.key, list(self.optuna_choices())))

    def optuna_choices(self) -> Iterator[Scalar]:
        """The choices as Optuna stores them: scalars as they are, lists as JSON text."""
        for choice in self.choices:
            yield json.dumps(list(choice)) if isinstance(choice, tuple) else choice

    def decode(self, stored: Any) -> Any:
        """A value as Optuna stored it → the value to put into the config."""
        if self.type == "categorical" and isinstance(stored, str):
            for choice in self.choices:
                if isinstance(choice, tuple) and json.dumps(list(choice)) == stored:
                    return list(choice)
        return stored

    def extremes(self) -> list[Any]:
        """The values at the ends of the range (every choice, for categoricals): what the
        config validation is asked about before a study starts."""
        if self.type == "categorical":
            return [list(c) if isinstance(c, tuple) else c for c in self.choices]
        return [self.low, self.high]


@dataclass(frozen=True)
class SearchSpace:
    """An ordered set of `Param`s, parsed and checked from a `[search]` table."""

    params: tuple[Param, ...]

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> SearchSpace:
        """Parse a `[search]` table (flat dotted keys, nested tables, or both)."""
        if not isinstance(table, Mapping):
            raise SearchSpaceError(
                f"[search] must be a table of parameters, got {type(table).__name__}"
            )
        params = [_parse_param(key, spec) for key, spec in _flatten(table, prefix="")]
        if not params:
            raise SearchSpaceError("[search] is empty: declare at least one parameter")
        _check_no_overlap([p.key for p in params])
        return cls(tuple(params))

    @property
    def keys(self) -> list[str]:
        """The dotted config keys this space varies, in declaration order."""
        return [p.key for p in self.params]

    def sample(self, trial: optuna.Trial) -> dict[str, Any]:
        """Ask ``trial`` for a value of every parameter: ``{dotted key: value}``."""
        return {p.key: p.suggest(trial) for p in self.params}

    def decode(self, stored: Mapping[str, Any]) -> dict[str, Any]:
        """Optuna's stored ``trial.params`` → config values (the ones this space declares)."""
        by_key = {p.key: p for p in self.params}
        return {k: by_key[k].decode(v) if k in by_key else v for k, v in stored.items()}

    def to_table(self) -> dict[str, dict[str, Any]]:
        """The space as a `[search]` table again (flat dotted keys): stored with the study."""
        out: dict[str, dict[str, Any]] = {}
        for p in self.params:
            spec: dict[str, Any] = {"type": p.type}
            if p.type == "categorical":
                spec["choices"] = p.extremes()
            else:
                spec.update(low=p.low, high=p.high)
                if p.log:
                    spec["log"] = True
                if p.step is not None:
                    spec["step"] = p.step
            out[p.key] = spec
        return out


def _flatten(table: Mapping[str, Any], prefix: str) -> Iterator[tuple[str, Any]]:
    """Yield ``(dotted key, spec)``: a table with a string ``type`` is a spec, others nest."""
    for name, value in table.items():
        key = f"{prefix}{name}"
        if isinstance(value, Mapping) and not isinstance(value.get("type"), str):
            if "type" in value:
                raise SearchSpaceError(
                    f"[search] {key}: 'type' must be one of {_type_names()}, got {value['type']!r}"
                )
            if not value or _SPEC_FIELDS & set(value):
                raise SearchSpaceError(
                    f"[search] {key}: missing 'type'; a parameter needs type = {_type_names()}"
                )
            yield from _flatten(value, prefix=f"{key}.")
        else:
            yield key, value


def _type_names() -> str:
    return " | ".join(f'"{t}"' for t in _FIELDS)


def _parse_param(key: str, spec: Any) -> Param:
    where = f"[search] {key}"
    if not key or any(not part for part in key.split(".")):
        raise SearchSpaceError(f"{where}: not a dotted config key like 'algo.lr'")
    if not isinstance(spec, Mapping):
        raise SearchSpaceError(
            f'{where}: expected a table like {{ type = "float", low = 0.0, high = 1.0 }}, '
            f"got {spec!r}"
        )
    kind = spec["type"]
    if kind not in _FIELDS:
        raise SearchSpaceError(f"{where}: 'type' must be one of {_type_names()}, got {kind!r}")
    unknown = sorted(set(spec) - _FIELDS[kind])
    if unknown:
        allowed = ", ".join(sorted(_FIELDS[kind]))
        raise SearchSpaceError(
            f"{where}: unknown field(s) {unknown} for a {kind}; allowed: {allowed}"
        )
    if kind == "categorical":
        return Param(key, "categorical", choices=_parse_choices(where, spec.get("choices")))
    return _parse_range(where, key, kind, spec)


def _parse_range(where: str, key: str, kind: ParamType, spec: Mapping[str, Any]) -> Param:
    number = float if kind == "float" else int
    bounds = {}
    for name in ("low", "high"):
        if name not in spec:
            raise SearchSpaceError(f"{where}: a {kind} needs '{name}'")
        value = spec[name]
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if kind == "int":
            ok = ok and float(value).is_integer()
        if not ok or not math.isfinite(value):
            raise SearchSpaceError(f"{where}: '{name}' must be a finite {kind}, got {value!r}")
        bounds[name] = number(value)
    low, high = bounds["low"], bounds["high"]
    if not low < high:
        raise SearchSpaceError(f"{where}: 'low' ({low}) must be < 'high' ({high})")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise SearchSpaceError(f"{where}: 'log' must be true or false, got {log!r}")
    if log and low <= 0:
        raise SearchSpaceError(f"{where}: a log scale needs 'low' > 0, got {low}")
    step = spec.get("step")
    if step is not None:
        if log:
            raise SearchSpaceError(f"{where}: 'step' and 'log = true' cannot be combined")
        ok = isinstance(step, int | float) and not isinstance(step, bool) and step > 0
        if kind == "int":
            ok = ok and float(step).is_integer()
        if not ok:
            raise SearchSpaceError(f"{where}: 'step' must be a positive {kind}, got {step!r}")
        step = number(step)
    return Param(key, kind, low=low, high=high, log=log, step=step)


def _parse_choices(where: str, choices: Any) -> tuple[Scalar | tuple[Scalar, ...], ...]:
    if not isinstance(choices, list) or not choices:
        raise SearchSpaceError(
            f"{where}: a categorical needs a non-empty list 'choices', got {choices!r}"
        )
    parsed: list[Scalar | tuple[Scalar, ...]] = []
    for choice in choices:
        if isinstance(choice, list) and all(isinstance(c, Scalar) for c in choice):
            parsed.append(tuple(choice))
        elif isinstance(choice, Scalar):
            parsed.append(choice)
        else:
            raise SearchSpaceError(
                f"{where}: each choice must be a number, string, boolean or a list of them, "
                f"got {choice!r}"
            )
    if len(set(parsed)) != len(parsed):
        raise SearchSpaceError(f"{where}: 'choices' has duplicates: {choices!r}")
    return tuple(parsed)


def _check_no_overlap(keys: list[str]) -> None:
    """Reject declaring both a table and a value inside it (``algo`` and ``algo.lr``)."""
    seen = set(keys)
    for key in keys:
        parts = key.split(".")
        for i in range(1, len(parts)):
            if ".".join(parts[:i]) in seen:
                raise SearchSpaceError(
                    f"[search] {key}: overlaps with '{'.'.join(parts[:i])}', which is also searched"
                )
