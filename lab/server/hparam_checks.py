"""Checks of an algorithm's hyper-parameters against its ``Config`` dataclass field: the type
from the field's annotation, the range from its default. The algorithms' dataclasses do not
validate (they are plain parameter records), so a bad value from a TOML file, a UI form or a
tuning trial would otherwise surface as a torch error deep inside training.
"""

from __future__ import annotations

import typing
from typing import Any

from lab.server.config_sections import ConfigError, check_integer, check_number

_UNIT_INTERVAL = {"gamma", "tau", "gae_lambda"}
# Hyper-parameters whose default is None (off, or derived from the spaces) but that must be
# > 0 when given; the other optional ones (SAC's target_entropy) take any finite number.
_POSITIVE_WHEN_GIVEN = {"clip_range_vf"}


def check_hparam(
    key: str, value: Any, default: Any, hint: Any, bounds: tuple[float, float] | None = None
) -> Any:
    """Check a hyper-parameter against its Config field: the type from the field's annotation,
    the range from its default (> 0 where the default is > 0, >= 0 where it is 0; gamma, tau,
    gae_lambda in (0, 1]). Lists (network sizes) are checked element by element; an optional
    field (default None) needs a value of its other type, as TOML has no null. A field that
    declares ``bounds`` (its dataclass metadata, e.g. PPO's ``log_std_init``) is checked
    against them instead of the sign rules."""
    if typing.get_origin(hint) in (tuple, list):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: must be a list like {list(default)!r}, got {value!r}")
        if not value:
            raise ConfigError(f"{key}: must not be empty (e.g. {list(default)!r})")
        (element, *_) = typing.get_args(hint)
        return [check_hparam(f"{key}[{i}]", v, default[0], element) for i, v in enumerate(value)]
    kinds = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    value = _check_type(key, value, kinds[0])
    if bounds is not None:
        low, high = bounds
        if not low <= value <= high:
            raise ConfigError(f"{key}: must be in [{low}, {high}], got {value}")
        return value
    _check_range(key, value, default)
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


def _check_range(key: str, value: Any, default: Any) -> None:
    """The sign and interval rules of `check_hparam` for a number already of the right type."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return
    name = key.rsplit(".", 1)[-1]
    if name in _UNIT_INTERVAL and not 0.0 < value <= 1.0:
        raise ConfigError(f"{key}: must be in (0, 1], got {value}")
    positive = name in _POSITIVE_WHEN_GIVEN if default is None else default > 0
    if positive and value <= 0:
        raise ConfigError(f"{key}: must be > 0, got {value}")
    if default == 0 and value < 0:
        raise ConfigError(f"{key}: must be >= 0, got {value}")
