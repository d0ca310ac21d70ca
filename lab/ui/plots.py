"""Live curves (uPlot): episodic return, evaluation success rate and any train.csv metric.

`Curves` follows the selected run and overlays any number of others: "Compare with" has a
checkbox per run under the runs folder and one per group of seeds ("cluttered_sac (3 seeds)"),
and every ticked run adds its curves, every ticked group the mean across its seeds with a
95 % band (normal approximation across seeds, as ``lab plot``), each over its whole range. The
return plot shows every episode's return as dots and a smoothed line; the training plot shows
the metric chosen under "Train metric" (the losses, alpha, entropy, steps/s that train.csv
records); "Smoothing" (0..0.99, TensorBoard's meaning: how much of the average before each
point it keeps) smooths returns and train metrics; "X axis" puts them against training steps
or wall-clock training seconds (train.csv's ``time_s``, pauses left out). Under the plots,
"Settings" tabulates the config keys whose values differ between the runs on the plots.

Each `poll` reads only the rows appended since the last one (lab/ui/curve_data.py's
`RunRows`) and resends a plot only when something arrived, so the app polls a few times a
second cheaply. uPlot's aligned mode has one x axis for all series, so the runs' points are
merged into one sorted axis (`overlay`), NaN where a curve has no point.

Neither axis is left to uPlot's autoscale. viser's chart takes new data without rescaling
(to keep the user's zoom), so an autoscaled y axis keeps the range of the first data it was
built with, and that autoscale skips null but not the NaN a Float64Array holds: every plot
gets a fixed y range round its values (`y_range`, in round steps so that it changes, and
the page rebuilds the chart, only now and then). viser 1.1 keeps a zoomed x axis by storing
the visible range relative to the data's extent; a chart built with no data (a run started in
the lab, before its first episode ends) has an extent of +inf..-inf, stores NaN for good and
draws nothing all run, with a nonsense axis ("-261 ... -259"), in every open tab. So x is
pinned too, from 0 to the runs' total steps (`x_range`; seconds: a round bound past the
newest point), which turns that bookkeeping off and still lets the user drag to zoom and
double-click to reset.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as up

from lab.server import Run
from lab.ui.curve_data import (
    RunRows,
    differing_settings,
    group_band,
    overlay,
    smooth,
    step_times,
    x_range,
    y_range,
)

log = logging.getLogger(__name__)

SMOOTHING = 0.9  # the Smoothing slider's start: each point keeps 90 % of the average before it
X_AXES = ("steps", "wall-clock s")
NO_METRIC = "–"
RETURN_COLOR = (30, 90, 230)
SUCCESS_COLOR = (40, 170, 80)
#: Line colours of the compared runs and groups, in the order they are ticked (then round).
COMPARE_COLORS = (
    (230, 120, 30),
    (150, 60, 200),
    (20, 160, 170),
    (200, 50, 90),
    (120, 110, 40),
    (90, 90, 90),
)
GROUP_PREFIX = "group:"


def _rgb(color: tuple[int, int, int], alpha: float = 1.0) -> str:
    return f"rgba({color[0]},{color[1]},{color[2]},{alpha})"


def _scales(x: tuple[float, float], y: tuple[float, float] | None) -> dict[str, up.Scale]:
    scales = {"x": up.Scale(time=False, range=x)}
    if y is not None:
        scales["y"] = up.Scale(range=y)
    return scales


@dataclass
class _Entry:
    """What one "Compare with" checkbox adds: one run, or a group's seeds."""

    label: str
    rows: list[RunRows]
    group: bool

    def update(self) -> bool:
        return any([r.update() for r in self.rows])  # every one reads (no short cut)


class Curves:
    """The "Curves" folder. Safe to call from the poller and from GUI handlers at once."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._server = server
        self._lock = threading.RLock()
        self.compare: dict[str, viser.GuiCheckboxHandle] = {}  # run id or group:NAME -> box
        self._runs: dict[str, Run] = {}
        self._shown: RunRows | None = None
        self._compared: dict[str, _Entry] = {}  # ticked key -> its rows, in tick order
        gui = server.gui
        with gui.add_folder("Curves"):
            self.x_axis = gui.add_dropdown("X axis", X_AXES, initial_value=X_AXES[0])
            self.smoothing = gui.add_slider("Smoothing", 0.0, 0.99, 0.01, SMOOTHING)
            self.compare_folder = gui.add_folder("Compare with", expand_by_default=False)
            empty = _scales((0.0, 1.0), None)
            self.return_plot = gui.add_uplot(
                data=(np.zeros(0),) * 3,
                series=self._series("step", "return", RETURN_COLOR, dots=True),
                title="Episodic return",
                scales=empty,
                aspect=1.6,
            )
            self.success_plot = gui.add_uplot(
                data=(np.zeros(0),) * 2,
                series=self._series("step", "success", SUCCESS_COLOR, dots=False),
                title="Evaluation success rate",
                scales=_scales((0.0, 1.0), (0.0, 1.0)),
                aspect=1.6,
            )
            self.metric = gui.add_dropdown("Train metric", (NO_METRIC,), initial_value=NO_METRIC)
            self.train_plot = gui.add_uplot(
                data=(np.zeros(0),) * 3,
                series=self._series("step", NO_METRIC, RETURN_COLOR, dots=True),
                title="Training (train.csv)",
                scales=empty,
                aspect=1.6,
            )
            self.settings_md = gui.add_markdown("")
        self._quiet = False  # the lab, not the user, is changing a control
        for control in (self.x_axis, self.smoothing, self.metric):
            control.on_update(lambda _: None if self._quiet else self._redraw())

    @property
    def points(self) -> int:
        """How many episode returns of the selected run the page was last sent (tests watch
        this grow; read from the plot's data, which the poller sends after reading)."""
        return int(np.count_nonzero(~np.isnan(self.return_plot.data[1])))

    @property
    def compared(self) -> list[str]:
        """The keys (run ids, ``group:NAME``) of what is overlaid now, in tick order."""
        return list(self._compared)

    # --- what is shown -----------------------------------------------------------------

    def set_runs(self, runs: dict[str, Run]) -> None:
        """The runs that can be compared (by id): a checkbox each, and one per group of two
        or more seeds, in the runs' order."""
        with self._lock:
            self._runs = runs
            groups: dict[str, list[str]] = {}
            for run_id, run in runs.items():
                groups.setdefault(run.group, []).append(run_id)
            keys = {k: k for k in runs}
            keys |= {f"{GROUP_PREFIX}{g}": g for g, ids in groups.items() if len(ids) > 1}
            gone = [k for k in self.compare if k not in keys]
            for key in gone:
                self.compare.pop(key).remove()
            with self.compare_folder:
                for key, name in keys.items():
                    if key not in self.compare:
                        label = name if key in runs else f"{name} ({len(groups[name])} seeds)"
                        self.compare[key] = self._checkbox(key, label)
            if any(self._compared.pop(k, None) for k in gone):
                self._redraw()

    def _checkbox(self, key: str, label: str) -> viser.GuiCheckboxHandle:
        box = self._server.gui.add_checkbox(label, False)
        box.on_update(lambda _: self.set_compared(key, bool(box.value)))
        return box

    def compare_group(self, run_ids: list[str]) -> None:
        """Overlay a group of seeds just started: each seed's curves and, for two or more,
        their mean with a 95 % band (ticks their checkboxes; the runs must be known)."""
        with self._lock:
            keys = list(run_ids)
            groups = {self._runs[r].group for r in run_ids if r in self._runs}
            if len(run_ids) > 1 and len(groups) == 1:
                keys.append(f"{GROUP_PREFIX}{groups.pop()}")
            for key in keys:
                box = self.compare.get(key)
                if box is not None:
                    box.value = True
                    self.set_compared(key, True)

    def show(self, run: Run | None) -> None:
        """Follow ``run`` from its first row (None: only the compared runs)."""
        with self._lock:
            self._shown = RunRows(run) if run is not None else None
            self._redraw()

    def set_compared(self, key: str, on: bool) -> None:
        """Overlay a run (its id) or a group (``group:NAME``) from its first row, or take it
        off the plots."""
        with self._lock:
            if on and key not in self._compared:
                entry = self._entry(key)
                if entry is None:
                    return
                self._compared[key] = entry
            elif not on:
                self._compared.pop(key, None)
            self._redraw()

    def _entry(self, key: str) -> _Entry | None:
        if key.startswith(GROUP_PREFIX):
            name = key.removeprefix(GROUP_PREFIX)
            members = [RunRows(r) for r in self._runs.values() if r.group == name]
            return _Entry(name, members, group=True) if members else None
        run = self._runs.get(key)
        return _Entry(key, [RunRows(run)], group=False) if run is not None else None

    # --- sending -----------------------------------------------------------------------

    def _redraw(self) -> None:
        """Series, data and the settings table from the first row (a control changed, or
        what is on the plots)."""
        with self._server.atomic():  # series and data change together in the page
            self._send_series()
            self.poll(force=True)
            self._send_settings()

    def poll(self, force: bool = False) -> None:
        """Read new metric rows and resend the plots when something arrived."""
        with self._lock:
            changed = force
            for entry in (self._shown, *self._compared.values()):
                if entry is not None:
                    changed |= entry.update()
            if not changed:
                return
            self._update_metrics()
            ret, ok, tr = self._return_data(), self._success_data(), self._train_data()
            runs = [] if self._seconds else self._all_runs()
            totals = [r.config.train.total_steps for r in runs]
            x = x_range(totals, np.concatenate([ret[0], ok[0], tr[0]]))  # one x for all
            with self._server.atomic():
                self._send(self.return_plot, ret, x, y_range(ret[1:]))
                self._send(self.success_plot, ok, x, (0.0, 1.0))
                self._send(self.train_plot, tr, x, y_range(tr[1:]))

    @staticmethod
    def _send(
        plot: viser.GuiUplotHandle,
        data: tuple[np.ndarray, ...],
        x: tuple[float, float],
        y: tuple[float, float] | None,
    ) -> None:
        """Send a plot's data, and its axes' ranges when they changed (which rebuilds the
        chart in the page, so only then; y None before there are values)."""
        scales = _scales(x, y)
        if plot.scales != scales:
            plot.scales = scales
        plot.data = data

    def _update_metrics(self) -> None:
        """Offer the train.csv metrics of the runs on the plots under "Train metric"."""
        names: list[str] = []
        for rows in self._all_rows():
            names += [m for m in rows.train_metrics if m not in names]
        options = (NO_METRIC, *names) if not names else tuple(names)
        if tuple(self.metric.options) != options:
            keep = self.metric.value if self.metric.value in options else options[0]
            self._quiet = True
            try:
                self.metric.options = options
                self.metric.value = keep
            finally:
                self._quiet = False
            self._send_series()  # the metric's name labels its series

    def _send_settings(self) -> None:
        configs: dict[str, dict] = {}
        if self._shown is not None:
            configs[self._shown.run.id] = self._shown.run.config.to_dict()
        for entry in self._compared.values():
            config = entry.rows[0].run.config.to_dict()
            if entry.group:  # its runs differ by their seeds alone: name them all
                seeds = sorted({r.run.config.train.seed for r in entry.rows})
                config.setdefault("train", {})["seed"] = ", ".join(map(str, seeds))
            configs[entry.label] = config
        rows = differing_settings(configs) if len(configs) > 1 else []
        if not rows:
            self.settings_md.content = "" if len(configs) < 2 else "Settings: all the same."
            return
        head = "| setting | " + " | ".join(configs) + " |"
        rule = "|---" * (len(configs) + 1) + "|"
        body = [f"| `{key}` | " + " | ".join(values) + " |" for key, values in rows]
        self.settings_md.content = "**Settings that differ**\n\n" + "\n".join([head, rule, *body])

    # --- series and data, one column per series ----------------------------------------

    @property
    def _seconds(self) -> bool:
        return self.x_axis.value == X_AXES[1]

    def _all_rows(self) -> list[RunRows]:
        shown = [self._shown] if self._shown is not None else []
        return shown + [r for e in self._compared.values() for r in e.rows]

    def _all_runs(self) -> list[Run]:
        return [r.run for r in self._all_rows()]

    def _x(self, rows: RunRows, steps: np.ndarray) -> np.ndarray:
        return step_times(rows.train, steps) if self._seconds else steps

    def _send_series(self) -> None:
        x_label = "seconds" if self._seconds else "step"
        self.return_plot.series = self._series(x_label, "return", RETURN_COLOR, dots=True)
        self.success_plot.series = self._series(x_label, "success", SUCCESS_COLOR, dots=False)
        metric = self.metric.value
        self.train_plot.series = self._series(x_label, metric, RETURN_COLOR, dots=True)
        self.return_plot.bands = self._bands(3)
        self.success_plot.bands = self._bands(2)
        self.train_plot.bands = self._bands(3)

    def _series(
        self, x_label: str, label: str, color: tuple[int, int, int], dots: bool
    ) -> tuple[up.Series, ...]:
        main = (
            (
                up.Series(label=label, stroke=_rgb(color, 0.35), width=0, points={"size": 3}),
                up.Series(label="smoothed", stroke=_rgb(color), width=2),
            )
            if dots
            else (up.Series(label=label, stroke=_rgb(color), width=2, points={"size": 5}),)
        )
        others: list[up.Series] = []
        for i, entry in enumerate(self._compared.values()):
            rgb = COMPARE_COLORS[i % len(COMPARE_COLORS)]
            others.append(up.Series(label=entry.label, stroke=_rgb(rgb), width=2))
            if entry.group:
                for edge in ("low", "high"):
                    edge_label = f"{entry.label} 95% {edge}"
                    others.append(up.Series(label=edge_label, stroke=_rgb(rgb, 0.0)))
        return (up.Series(label=x_label), *main, *others)

    def _bands(self, first: int) -> tuple[up.Band, ...] | None:
        """uPlot bands filling each group's 95 % band (its low and high series)."""
        bands, index = [], first
        for i, entry in enumerate(self._compared.values()):
            if entry.group:
                rgb = COMPARE_COLORS[i % len(COMPARE_COLORS)]
                bands.append(up.Band(series=(index + 2, index + 1), fill=_rgb(rgb, 0.18)))
                index += 3
            else:
                index += 1
        return tuple(bands) or None

    def _blocks(
        self, table: str, column: str, smoothed: bool
    ) -> list[tuple[np.ndarray, list[np.ndarray]]]:
        """One block per compared entry: a run's (smoothed) curve, a group's mean and band."""
        blocks = []
        keep = float(self.smoothing.value)
        for entry in self._compared.values():
            curves = []
            for rows in entry.rows:
                steps, y = rows.column(table, column)
                curves.append((self._x(rows, steps), smooth(y, keep) if smoothed else y))
            if entry.group:
                grid, mean, low, high = group_band(curves)
                blocks.append((grid, [mean, low, high]))
            else:
                blocks.append((curves[0][0], [curves[0][1]]))
        return blocks

    def _main(self, table: str, column: str, dots: bool) -> tuple[np.ndarray, list[np.ndarray]]:
        width = 2 if dots else 1
        if self._shown is None:
            return np.zeros(0), [np.zeros(0)] * width
        steps, y = self._shown.column(table, column)
        x = self._x(self._shown, steps)
        return (x, [y, smooth(y, float(self.smoothing.value))]) if dots else (x, [y])

    def _return_data(self) -> tuple[np.ndarray, ...]:
        blocks = self._blocks("episodes", "return", smoothed=True)
        return overlay([self._main("episodes", "return", dots=True), *blocks])

    def _success_data(self) -> tuple[np.ndarray, ...]:
        blocks = self._blocks("evals", "success_rate", smoothed=False)
        return overlay([self._main("evals", "success_rate", dots=False), *blocks])

    def _train_data(self) -> tuple[np.ndarray, ...]:
        metric = self.metric.value
        blocks = self._blocks("train", metric, smoothed=True)
        return overlay([self._main("train", metric, dots=True), *blocks])
