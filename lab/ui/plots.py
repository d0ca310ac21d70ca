"""Live curves (uPlot): episodic return and evaluation success rate against steps.

`Curves` follows one run, the selected one, and overlays any number of others: each run under
the runs folder has a checkbox in "Compare with", and every ticked run adds its smoothed return
and its success rate to the plots, over its own whole range of steps (a longer or a shorter run
is shown as far as it goes). Each `poll` reads only the rows appended since the last one
(lab.server's ``MetricTail``; a resumed run that rewrote its files starts over) and resends the
plot data only when something arrived, so the app can poll a few times per second cheaply. The
return plot shows every episode's return as dots and an exponential moving average as a line.

uPlot's aligned mode has one x axis for all series, so the runs' steps are merged into one
sorted axis (`overlay`): each curve has its values at its own steps and NaN at the others',
which uPlot leaves out of its dots and bridges in its lines. The y axis is never left to
uPlot's autoscale: viser's chart takes new data without rescaling (``resetScales={false}``,
to keep the user's zoom), so an autoscaled axis keeps the range of the first data it was
built with (a chart made before the first episode ends has none and draws nothing, one made
on two returns clips every later one); and that autoscale skips only null, which the
Float64Array viser sends cannot hold, not the NaN of a column with gaps. So the return plot
always gets a fixed y range round its values (`y_range`), in round steps so that it changes,
and the page rebuilds the chart, only now and then; the success plot's is 0..1.

The x axis is never autoscaled either: both plots run over 0..the longest shown run's
total steps (`x_range`). viser 1.1's chart keeps a zoomed x axis across data pushes by storing
the visible x range relative to the data's extent; a chart built with no data (a run started
in the lab, before its first episode ends) has an extent of +inf..-inf, stores NaN for good,
and draws nothing for the whole run with a nonsense axis ("-261 ... -259") in every open tab.
A fixed range turns that autoscale off (viser's client skips it for a scale that is not
auto) and still lets the user drag to zoom and double-click to reset.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import viser
import viser.uplot as up

from lab.server import MetricTail, Run

log = logging.getLogger(__name__)

SMOOTHING = 0.1  # EMA weight of the newest episode
RETURN_COLOR = (30, 90, 230)
SUCCESS_COLOR = (40, 170, 80)
#: Line colours of the compared runs, in the order they are ticked (then round again).
COMPARE_COLORS = (
    (230, 120, 30),
    (150, 60, 200),
    (20, 160, 170),
    (200, 50, 90),
    (120, 110, 40),
    (90, 90, 90),
)


def ema(values: np.ndarray, alpha: float = SMOOTHING) -> np.ndarray:
    """Bias-corrected exponential moving average (the first point is the first value)."""
    return ema_from(values, (0.0, 0.0), alpha)[0]


def ema_from(
    values: np.ndarray, state: tuple[float, float], alpha: float = SMOOTHING
) -> tuple[np.ndarray, tuple[float, float]]:
    """`ema` of ``values`` continuing from ``state`` (the running sum and weight after the
    values before them), and the state after them: new rows are smoothed without the old."""
    out = np.empty(len(values), dtype=np.float64)
    acc, weight = state
    for i, v in enumerate(values):
        acc = (1 - alpha) * acc + alpha * v
        weight = (1 - alpha) * weight + alpha
        out[i] = acc / weight
    return out, (acc, weight)


def overlay(blocks: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]]) -> tuple[np.ndarray, ...]:
    """uPlot data for curves sampled at different steps: ``blocks`` is (steps, [values...]) per
    run; the result is every block's steps, sorted (stable: repeated steps all stay), then one
    column per value array with its values at its own block's steps and NaN elsewhere."""
    x = np.concatenate([steps for steps, _ in blocks])
    order = np.argsort(x, kind="stable")
    columns, start = [], 0
    for steps, values in blocks:
        for y in values:
            column = np.full(len(x), np.nan)
            column[start : start + len(steps)] = y
            columns.append(column[order])
        start += len(steps)
    return (x[order], *columns)


def y_range(columns: Sequence[np.ndarray]) -> tuple[float, float] | None:
    """A fixed y range for ``columns``: their finite values with a margin, out to whole steps
    of half a decade of their span (so that it changes only now and then); None when there
    are no values."""
    values = np.concatenate([np.asarray(c, dtype=np.float64) for c in columns])
    finite = values[np.isfinite(values)]
    if len(finite) == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if hi == lo:
        return lo - 1.0, hi + 1.0
    step = 10.0 ** math.floor(math.log10(hi - lo)) / 2
    pad = 0.05 * (hi - lo)
    return math.floor((lo - pad) / step) * step, math.ceil((hi + pad) / step) * step


def x_range(runs: Sequence[Run], x: np.ndarray) -> tuple[float, float]:
    """The x axis of both plots: from step 0 to the longest of ``runs``' total steps, or
    further where a row lies beyond (0..1 when there is nothing), so a live run's curve grows
    from left to right on an axis that stays put."""
    total = max((float(r.config.train.total_steps) for r in runs), default=1.0)
    last = float(np.nanmax(x)) if len(x) else 0.0
    return 0.0, max(total, last, 1.0)


def _scales(x: tuple[float, float], y: tuple[float, float] | None) -> dict[str, up.Scale]:
    scales = {"x": up.Scale(time=False, range=x)}
    if y is not None:
        scales["y"] = up.Scale(range=y)
    return scales


def _rgb(color: tuple[int, int, int], alpha: float = 1.0) -> str:
    return f"rgba({color[0]},{color[1]},{color[2]},{alpha})"


@dataclass
class _Series:
    """The rows read so far of one run's metric file, and their `ema` (``smooth``), extended
    as rows arrive rather than recomputed over the whole run at every poll."""

    tail: MetricTail
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    smooth: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _ema: tuple[float, float] = (0.0, 0.0)

    def update(self, column: str) -> bool:
        """Read new rows; True when the series changed."""
        rows: pd.DataFrame = self.tail.read()
        if self.tail.rewound:
            self.x, self.y, self.smooth = np.zeros(0), np.zeros(0), np.zeros(0)
            self._ema = (0.0, 0.0)
        if rows.empty or column not in rows:
            return self.tail.rewound
        rows = rows.sort_values("step", kind="stable")  # episodes ending together: file order
        y = rows[column].to_numpy(dtype=np.float64)
        smooth, self._ema = ema_from(y, self._ema)
        self.x = np.concatenate([self.x, rows["step"].to_numpy(dtype=np.float64)])
        self.y = np.concatenate([self.y, y])
        self.smooth = np.concatenate([self.smooth, smooth])
        return True


@dataclass
class _Curves:
    """One run's two series: episode returns and evaluation success rates."""

    returns: _Series
    success: _Series

    @classmethod
    def of(cls, run: Run) -> _Curves:
        return cls(_Series(run.tail("episodes")), _Series(run.tail("evals")))

    def update(self) -> tuple[bool, bool]:
        """Read new rows: (returns changed, success rates changed)."""
        return self.returns.update("return"), self.success.update("success_rate")


class Curves:
    """The "Curves" folder: return and success-rate plots of the selected run and of the runs
    ticked in "Compare with". Safe to call from the poller and from GUI handlers at once."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._server = server
        self._lock = threading.RLock()
        self.compare: dict[str, viser.GuiCheckboxHandle] = {}  # run id -> its checkbox
        self._runs: dict[str, Run] = {}
        self._shown: _Curves | None = None
        self._shown_run: Run | None = None
        self._compared: dict[str, _Curves] = {}  # ticked run id -> its curves, in tick order
        gui = server.gui
        with gui.add_folder("Curves"):
            self.compare_folder = gui.add_folder("Compare with", expand_by_default=False)
            self.return_plot = gui.add_uplot(
                data=(np.zeros(0),) * 3,
                series=self._return_series(),
                title="Episodic return",
                scales=_scales((0.0, 1.0), None),
                aspect=1.6,
            )
            self.success_plot = gui.add_uplot(
                data=(np.zeros(0),) * 2,
                series=self._success_series(),
                title="Evaluation success rate",
                scales=_scales((0.0, 1.0), (0.0, 1.0)),
                aspect=1.6,
            )

    @property
    def points(self) -> int:
        """How many episode returns of the selected run the page was last sent (tests watch
        this grow).

        Read from the plot's data, not from the series being read: ``poll`` runs on the app's
        thread and extends the series before it sends them, so the series can be ahead."""
        return int(np.count_nonzero(~np.isnan(self.return_plot.data[1])))

    @property
    def compared(self) -> list[str]:
        """The ids of the runs overlaid now, in the order they were ticked."""
        return list(self._compared)

    def set_runs(self, runs: dict[str, Run]) -> None:
        """The runs that can be compared (by id): one checkbox each, in the runs' order."""
        with self._lock:
            self._runs = runs
            gone = [r for r in self.compare if r not in runs]
            for run_id in gone:
                self.compare.pop(run_id).remove()
            with self.compare_folder:
                for run_id in runs:
                    if run_id not in self.compare:
                        self.compare[run_id] = self._checkbox(run_id)
            if any(self._compared.pop(run_id, None) for run_id in gone):
                self._redraw()

    def _checkbox(self, run_id: str) -> viser.GuiCheckboxHandle:
        box = self._server.gui.add_checkbox(run_id, False)
        box.on_update(lambda _: self.set_compared(run_id, bool(box.value)))
        return box

    def show(self, run: Run | None) -> None:
        """Follow ``run`` from its first row (None: only the compared runs)."""
        with self._lock:
            self._shown = _Curves.of(run) if run is not None else None
            self._shown_run = run
            self.poll(force=True)

    def set_compared(self, run_id: str, on: bool) -> None:
        """Overlay run ``run_id`` (from its first row) or take it off the plots."""
        with self._lock:
            run = self._runs.get(run_id)
            if on and run is not None and run_id not in self._compared:
                self._compared[run_id] = _Curves.of(run)
            elif not on:
                self._compared.pop(run_id, None)
            self._redraw()

    def _redraw(self) -> None:
        """Send both plots' series (one per compared run) and their data from the first row."""
        with self._server.atomic():  # series and data change together in the page
            self.return_plot.series = self._return_series()
            self.success_plot.series = self._success_series()
            self.poll(force=True)

    def poll(self, force: bool = False) -> None:
        """Read new metric rows and redraw the plots that changed."""
        with self._lock:
            changed_ret, changed_ok = force, force
            for curves in (self._shown, *self._compared.values()):
                if curves is not None:
                    ret, ok = curves.update()
                    changed_ret, changed_ok = changed_ret | ret, changed_ok | ok
            ret = self._return_data() if changed_ret else self.return_plot.data
            ok = self._success_data() if changed_ok else self.success_plot.data
            runs = [r for r in (self._shown_run, *self._compared_runs()) if r is not None]
            x = x_range(runs, np.concatenate([ret[0], ok[0]]))  # one x axis for both
            with self._server.atomic():
                self._send(self.return_plot, ret if changed_ret else None, x, y_range(ret[1:]))
                self._send(self.success_plot, ok if changed_ok else None, x, (0.0, 1.0))

    def _compared_runs(self) -> list[Run]:
        return [self._runs[r] for r in self._compared if r in self._runs]

    @staticmethod
    def _send(
        plot: viser.GuiUplotHandle,
        data: tuple[np.ndarray, ...] | None,
        x: tuple[float, float],
        y: tuple[float, float] | None,
    ) -> None:
        """Send a plot's new ``data`` (None: unchanged), and its axes' ranges (module
        docstring: both pinned; y None before there are values) when they changed, which
        rebuilds the chart in the page, so only then."""
        scales = _scales(x, y)
        if plot.scales != scales:
            plot.scales = scales
        if data is not None:
            plot.data = data

    # --- series and data, one column per series ----------------------------------------

    def _compare_series(self) -> list[up.Series]:
        return [
            up.Series(label=run_id, stroke=_rgb(COMPARE_COLORS[i % len(COMPARE_COLORS)]), width=2)
            for i, run_id in enumerate(self._compared)
        ]

    def _return_series(self) -> tuple[up.Series, ...]:
        return (
            up.Series(label="step"),
            up.Series(
                label="return",
                stroke=_rgb(RETURN_COLOR, 0.35),
                width=0,
                points={"show": True, "size": 3},
            ),
            up.Series(label="smoothed", stroke=_rgb(RETURN_COLOR), width=2),
            *self._compare_series(),
        )

    def _success_series(self) -> tuple[up.Series, ...]:
        return (
            up.Series(label="step"),
            up.Series(
                label="success",
                stroke=_rgb(SUCCESS_COLOR),
                width=2,
                points={"show": True, "size": 5},
            ),
            *self._compare_series(),
        )

    def _return_data(self) -> tuple[np.ndarray, ...]:
        s = self._shown.returns if self._shown is not None else None
        main = (s.x, [s.y, s.smooth]) if s is not None else (np.zeros(0), [np.zeros(0)] * 2)
        others = [(c.returns.x, [c.returns.smooth]) for c in self._compared.values()]
        return overlay([main, *others])

    def _success_data(self) -> tuple[np.ndarray, ...]:
        s = self._shown.success if self._shown is not None else None
        main = (s.x, [s.y]) if s is not None else (np.zeros(0), [np.zeros(0)])
        others = [(c.success.x, [c.success.y]) for c in self._compared.values()]
        return overlay([main, *others])
