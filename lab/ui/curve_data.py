"""The numbers behind the lab's curves, without viser: smoothing, merging runs sampled at
different steps onto one axis, fixed axis ranges, steps to wall-clock seconds, the mean and
95 % band of a group of seeds, and the settings in which runs differ.

`RunRows` reads one run's three metric files as they grow (lab.server's ``MetricTail``: only
the rows appended since the last read; a resumed run that rewrote a file starts over).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from lab.server import MetricTail, Run
from lab.server.plotting import mean_band

#: train.csv columns that are bookkeeping, not a metric to plot.
TRAIN_BOOKKEEPING = ("step", "time_s")
GRID = 100  # points of a group's mean curve


def smooth(values: np.ndarray, smoothing: float) -> np.ndarray:
    """Bias-corrected exponential moving average keeping ``smoothing`` (0..0.99) of the
    average before each point (TensorBoard's "smoothing"; 0: the raw values; pandas'
    ``ewm(adjust=True)``: the first point is the first value, NaN is skipped)."""
    if len(values) == 0:
        return np.zeros(0)
    alpha = 1.0 - min(max(float(smoothing), 0.0), 0.99)
    return pd.Series(values).ewm(alpha=alpha, adjust=True, ignore_na=True).mean().to_numpy()


def overlay(blocks: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]]) -> tuple[np.ndarray, ...]:
    """uPlot data for curves sampled at different x: ``blocks`` is (x, [values...]) per curve
    group; the result is every block's x, sorted (stable: repeated x all stay), then one
    column per value array with its values at its own block's x and NaN elsewhere (which
    uPlot leaves out of its dots and bridges in its lines)."""
    x = np.concatenate([np.asarray(xs, dtype=np.float64) for xs, _ in blocks])
    order = np.argsort(x, kind="stable")
    columns, start = [], 0
    for xs, values in blocks:
        for y in values:
            column = np.full(len(x), np.nan)
            column[start : start + len(xs)] = y
            columns.append(column[order])
        start += len(xs)
    return (x[order], *columns)


def nice_ceiling(value: float) -> float:
    """``value`` rounded up to 1, 2 or 5 times a power of ten (so an axis grows in steps)."""
    if value <= 0:
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    return next(m * power for m in (1, 2, 5, 10) if m * power >= value)


def y_range(columns: Sequence[np.ndarray]) -> tuple[float, float] | None:
    """A fixed y range for ``columns``: their finite values with a margin, out to whole steps
    of half a decade of their span (so that it changes only now and then); None when there
    are no values."""
    values = np.concatenate([np.asarray(c, dtype=np.float64) for c in columns] or [np.zeros(0)])
    finite = values[np.isfinite(values)]
    if len(finite) == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if hi == lo:
        return lo - 1.0, hi + 1.0
    step = 10.0 ** math.floor(math.log10(hi - lo)) / 2
    pad = 0.05 * (hi - lo)
    return math.floor((lo - pad) / step) * step, math.ceil((hi + pad) / step) * step


def x_range(totals: Iterable[float], x: np.ndarray) -> tuple[float, float]:
    """An x axis from 0 to the largest of ``totals`` (the runs' total steps; none for
    seconds), or further where a point of ``x`` lies beyond, in round steps when there is no
    total to reach (0..1 when there is nothing)."""
    total = max(totals, default=0.0)
    finite = np.asarray(x, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    last = float(finite.max()) if len(finite) else 0.0
    if last > total:
        total = last if total > 0 else nice_ceiling(last)
    return 0.0, max(total, 1.0)


def step_times(train: pd.DataFrame, steps: np.ndarray) -> np.ndarray:
    """Wall-clock training seconds (train.csv's ``time_s``: pauses left out) at ``steps``,
    interpolated between train.csv's rows from (0, 0), and past the last row at its rate;
    NaN before there is any row."""
    steps = np.asarray(steps, dtype=np.float64)
    if train.empty:
        return np.full(len(steps), np.nan)
    s = np.concatenate([[0.0], train["step"].to_numpy(dtype=np.float64)])
    t = np.concatenate([[0.0], train["time_s"].to_numpy(dtype=np.float64)])
    out = np.interp(steps, s, t)
    rate = (t[-1] / s[-1]) if s[-1] > 0 else 0.0
    beyond = steps > s[-1]
    out[beyond] = t[-1] + (steps[beyond] - s[-1]) * rate
    return out


def group_band(
    curves: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x, mean, low, high) of a group's curves (x, y) on `GRID` points where every one of
    them has data: the mean across seeds and its 95 % band (normal approximation, as
    ``lab plot``). Empty arrays when some curve has fewer than two points."""
    usable = [(x, y) for x, y in curves if len(x) >= 2]
    if not usable or len(usable) < len(curves):
        empty = np.zeros(0)
        return empty, empty, empty, empty
    lo = max(float(x[0]) for x, _ in usable)
    hi = min(float(x[-1]) for x, _ in usable)
    if hi <= lo:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    grid = np.linspace(lo, hi, GRID)
    series = [pd.Series(y, index=x).groupby(level=0).last() for x, y in usable]
    mean, half = mean_band(series, grid)
    return grid, mean, mean - half, mean + half


def differing_settings(configs: dict[str, dict[str, Any]]) -> list[tuple[str, list[str]]]:
    """The dotted config keys whose values differ between the runs ``configs`` (run label ->
    ``config.to_dict()``), each with its value in every run ("–" where a run lacks it)."""
    flat = {label: _flatten(c) for label, c in configs.items()}
    keys = sorted(set().union(*(f.keys() for f in flat.values()))) if flat else []
    out = []
    for key in keys:
        values = [_short(flat[label].get(key, "–")) for label in configs]
        if len(set(values)) > 1:
            out.append((key, values))
    return out


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and key != "inline":
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def _short(value: Any) -> str:
    if isinstance(value, dict):  # an inline world: its name says which
        return str(value.get("name") or "inline world")
    text = str(value)
    return text if len(text) <= 24 else text[:23] + "…"


@dataclass
class RunRows:
    """The rows read so far of one run's episodes, evals and train files."""

    run: Run
    episodes: pd.DataFrame = field(default_factory=pd.DataFrame)
    evals: pd.DataFrame = field(default_factory=pd.DataFrame)
    train: pd.DataFrame = field(default_factory=pd.DataFrame)
    _tails: dict[str, MetricTail] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._tails = {name: self.run.tail(name) for name in ("episodes", "evals", "train")}

    def update(self) -> bool:
        """Read new rows; True when anything changed."""
        changed = False
        for name, tail in self._tails.items():
            rows = tail.read()
            if tail.rewound:
                setattr(self, name, pd.DataFrame())
                changed = True
            if not rows.empty:
                rows = rows.sort_values("step", kind="stable")  # ended together: file order
                old = getattr(self, name)
                setattr(self, name, rows if old.empty else pd.concat([old, rows]))
                changed = True
        return changed

    def column(self, table: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, values) of ``name`` in ``table`` ("episodes", "evals", "train"), rows
        where it has a value."""
        rows = getattr(self, table)
        if rows.empty or name not in rows:
            return np.zeros(0), np.zeros(0)
        rows = rows[["step", name]].dropna()
        return rows["step"].to_numpy(dtype=np.float64), rows[name].to_numpy(dtype=np.float64)

    @property
    def train_metrics(self) -> list[str]:
        """The train.csv columns that can be plotted (losses, alpha, entropy, steps/s...)."""
        return [c for c in self.train.columns if c not in TRAIN_BOOKKEEPING]
