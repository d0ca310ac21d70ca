"""Live curves (uPlot): episodic return and evaluation success rate against steps.

`Curves` follows one run (plus, optionally, one other run to compare with). Each `poll` reads only
the rows appended since the last one (lab.server's ``MetricTail``; a resumed run that rewrote its
files starts over) and resends the plot data only when something arrived, so the app can poll a
few times per second cheaply. The return plot shows every episode's return as dots and an
exponential moving average as a line; the comparison run's smoothed curve is resampled onto the
same steps, because uPlot's aligned mode needs one shared x axis.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import viser
import viser.uplot as up

from lab.server import MetricTail, Run

log = logging.getLogger(__name__)

SMOOTHING = 0.1  # EMA weight of the newest episode
NONE = "none"


def ema(values: np.ndarray, alpha: float = SMOOTHING) -> np.ndarray:
    """Bias-corrected exponential moving average (the first point is the first value)."""
    out = np.empty(len(values), dtype=np.float64)
    acc, weight = 0.0, 0.0
    for i, v in enumerate(values):
        acc = (1 - alpha) * acc + alpha * v
        weight = (1 - alpha) * weight + alpha
        out[i] = acc / weight
    return out


@dataclass
class _Series:
    """The rows read so far of one run's metric file."""

    tail: MetricTail
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def update(self, column: str) -> bool:
        """Read new rows; True when the series changed."""
        rows: pd.DataFrame = self.tail.read()
        if self.tail.rewound:
            self.x, self.y = np.zeros(0), np.zeros(0)
        if rows.empty or column not in rows:
            return self.tail.rewound
        rows = rows.sort_values("step")
        self.x = np.concatenate([self.x, rows["step"].to_numpy(dtype=np.float64)])
        self.y = np.concatenate([self.y, rows[column].to_numpy(dtype=np.float64)])
        return True


class Curves:
    """The "Curves" folder: return and success-rate plots for the selected run."""

    def __init__(self, server: viser.ViserServer) -> None:
        gui = server.gui
        with gui.add_folder("Curves"):
            self.compare = gui.add_dropdown("Compare with", (NONE,), initial_value=NONE)
            self.return_plot = gui.add_uplot(
                data=(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)),
                series=(
                    up.Series(label="step"),
                    up.Series(
                        label="return",
                        stroke="rgba(30,90,230,0.35)",
                        width=0,
                        points={"show": True, "size": 3},
                    ),
                    up.Series(label="smoothed", stroke="rgb(30,90,230)", width=2),
                    up.Series(label="compare", stroke="rgb(230,120,30)", width=2),
                ),
                title="Episodic return",
                scales={"x": up.Scale(time=False)},
                aspect=1.6,
            )
            self.success_plot = gui.add_uplot(
                data=(np.zeros(0), np.zeros(0), np.zeros(0)),
                series=(
                    up.Series(label="step"),
                    up.Series(
                        label="success",
                        stroke="rgb(40,170,80)",
                        width=2,
                        points={"show": True, "size": 5},
                    ),
                    up.Series(label="compare", stroke="rgb(230,120,30)", width=2),
                ),
                title="Evaluation success rate",
                scales={"x": up.Scale(time=False), "y": up.Scale(range=(0.0, 1.0))},
                aspect=1.6,
            )
        self._runs: dict[str, Run] = {}
        self._run: Run | None = None
        self._episodes: _Series | None = None
        self._evals: _Series | None = None
        self._cmp_id = NONE
        self._cmp_episodes: _Series | None = None
        self._cmp_evals: _Series | None = None
        self.compare.on_update(lambda _: self._set_compare(self.compare.value))

    @property
    def points(self) -> int:
        """How many episode returns the page was last sent (tests watch this grow).

        Read from the plot's data, not from the series being read: ``poll`` runs on the app's
        thread and extends the series before it sends them, so the series can be ahead."""
        return len(self.return_plot.data[0])

    def set_runs(self, runs: dict[str, Run]) -> None:
        """The runs that can be compared against (by id)."""
        self._runs = runs
        options = (NONE, *runs)
        if tuple(self.compare.options) != options:
            self.compare.options = options

    def show(self, run: Run | None) -> None:
        """Follow ``run`` from its first row (None: empty plots)."""
        self._run = run
        self._episodes = _Series(run.tail("episodes")) if run is not None else None
        self._evals = _Series(run.tail("evals")) if run is not None else None
        self.poll(force=True)

    def _set_compare(self, run_id: str) -> None:
        self._cmp_id = run_id
        run = self._runs.get(run_id)
        self._cmp_episodes = _Series(run.tail("episodes")) if run is not None else None
        self._cmp_evals = _Series(run.tail("evals")) if run is not None else None
        self.poll(force=True)

    def poll(self, force: bool = False) -> None:
        """Read new metric rows and redraw the plots that changed."""
        changed_ret = _update(self._episodes, "return") | _update(self._cmp_episodes, "return")
        changed_ok = _update(self._evals, "success_rate") | _update(self._cmp_evals, "success_rate")
        if changed_ret or force:
            self.return_plot.data = self._return_data()
        if changed_ok or force:
            self.success_plot.data = self._success_data()

    def _return_data(self) -> tuple[np.ndarray, ...]:
        s = self._episodes
        if s is None or len(s.x) == 0:
            return (np.zeros(0),) * 4
        return (s.x, s.y, ema(s.y), _resampled(self._cmp_episodes, s.x, smooth=True))

    def _success_data(self) -> tuple[np.ndarray, ...]:
        s = self._evals
        if s is None or len(s.x) == 0:
            return (np.zeros(0),) * 3
        return (s.x, s.y, _resampled(self._cmp_evals, s.x, smooth=False))


def _update(series: _Series | None, column: str) -> bool:
    return series.update(column) if series is not None else False


def _resampled(series: _Series | None, x: np.ndarray, smooth: bool) -> np.ndarray:
    """The comparison run's curve at steps ``x`` (its last value beyond its end; NaN if none)."""
    if series is None or len(series.x) == 0:
        return np.full(len(x), np.nan)
    y = ema(series.y) if smooth else series.y
    out = np.interp(x, series.x, y)
    out[x < series.x[0]] = np.nan
    return out
