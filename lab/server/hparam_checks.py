"""Checks of an algorithm's hyper-parameters against its ``Config`` dataclass field: the type
from the field's annotation, the range the field declares (lab.algos.hparams). The algorithms'
dataclasses do not validate (they are plain parameter records), so a bad value from a TOML
file, a UI form or a tuning trial would otherwise surface as a torch error deep inside training.
Nothing here guesses a range: a field that declares none (a user's own algorithm's) takes any
value of its type.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from lab.algos.hparams import Range, declared_range
from lab.server.config_sections import ConfigError, check_integer, check_number


def check_hparam(key: str, value: Any, field: dataclasses.Field, hint: Any) -> Any:
    """``value`` checked against Config ``field`` (its annotation ``hint``): of the annotated
    type (ints may stand in for floats, whole floats for ints) and within the field's range.
    Lists (network sizes) are checked element by element; an optional field (default None)
    needs a value of its other type, as TOML has no null. Raises ConfigError naming ``key``."""
    allowed = declared_range(field)
    if typing.get_origin(hint) in (tuple, list):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: must be a list like {list(field.default)!r}, got {value!r}")
        if not value:
            raise ConfigError(f"{key}: must not be empty (e.g. {list(field.default)!r})")
        (element, *_) = typing.get_args(hint)
        return [_check_one(f"{key}[{i}]", v, element, allowed) for i, v in enumerate(value)]
    kinds = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    return _check_one(key, value, kinds[0], allowed)


def _check_one(key: str, value: Any, kind: Any, allowed: Range | None) -> Any:
    """One value of type ``kind`` within ``allowed`` (None: any)."""
    value = _check_type(key, value, kind)
    if allowed is not None and kind is not bool and not allowed.contains(value):
        raise ConfigError(f"{key}: must be {allowed.describe()}, got {value}")
    return value


def _check_type(key: str, value: Any, kind: Any) -> Any:
    """`value` as a `kind` (ints may stand in for floats, whole floats for ints), or ConfigError."""
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return value
    check = {int: check_integer, float: check_number}.get(kind)
    if check is not None:
        try:
            return check(value)
        except ValueError as err:
            raise ConfigError(f"{key}: {err}") from None
    if not isinstance(value, kind):
        raise ConfigError(f"{key}: must be {kind.__name__}, got {value!r}")
    return value
