"""Declared ranges of hyper-parameters: each algorithm's ``Config`` field says what it allows.

``hparam(default, gt=..., ge=..., lt=..., le=...)`` is a dataclass field whose metadata holds a
`Range`, written where the hyper-parameter is defined::

    learning_starts: int = hparam(10_000, ge=0)   # 0: no random warm-up
    gamma: float = hparam(0.99, gt=0.0, le=1.0)

The Configs stay plain parameter records (constructing one checks nothing); whoever takes
values from outside — lab.server's experiment configs, UI forms, tuning trials — checks them
against `declared_range` and names the field and this range in its error. For a field of
numbers (``hidden``) the range applies to every element. ``hparam(None)`` declares a field that
takes any finite number. Every number field of the shipped algorithms' Configs declares one
(tests/server/test_hparam_ranges.py holds them to it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

RANGE_KEY = "range"


@dataclass(frozen=True)
class Range:
    """Allowed values of a number: each side open (``gt``/``lt``), closed (``ge``/``le``) or
    unbounded (both None)."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def __post_init__(self) -> None:
        if self.gt is not None and self.ge is not None:
            raise ValueError("Range: give gt or ge, not both")
        if self.lt is not None and self.le is not None:
            raise ValueError("Range: give lt or le, not both")

    def contains(self, value: float) -> bool:
        """True when ``value`` is finite and within every bound."""
        return (
            math.isfinite(value)
            and (self.gt is None or value > self.gt)
            and (self.ge is None or value >= self.ge)
            and (self.lt is None or value < self.lt)
            and (self.le is None or value <= self.le)
        )

    def describe(self) -> str:
        """What an error says a value must be: "> 0", ">= 0", "in (0, 1]", "a finite number"."""
        low = ("(", self.gt) if self.gt is not None else ("[", self.ge)
        high = (")", self.lt) if self.lt is not None else ("]", self.le)
        if low[1] is not None and high[1] is not None:
            return f"in {low[0]}{low[1]}, {high[1]}{high[0]}"
        if low[1] is not None:
            return f"{'>' if low[0] == '(' else '>='} {low[1]}"
        if high[1] is not None:
            return f"{'<' if high[0] == ')' else '<='} {high[1]}"
        return "a finite number"


def hparam(
    default: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A Config field with ``default`` and its declared `Range`."""
    return dataclasses.field(default=default, metadata={RANGE_KEY: Range(gt, ge, lt, le)})


def declared_range(field: dataclasses.Field) -> Range | None:
    """The range a Config field declares with `hparam`, or None (a flag, or a field that
    declares nothing: then any value of its type is allowed)."""
    return field.metadata.get(RANGE_KEY)
