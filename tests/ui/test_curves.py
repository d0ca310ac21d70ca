"""The Curves folder: the selected run's return and success-rate plots, and any number of other
runs overlaid, each over its whole range of steps."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lab.server import Run
from lab.sim import World
from lab.ui.app import LabApp
from lab.ui.curve_data import overlay, smooth, y_range
from lab.ui.plots import SMOOTHING
from tests.ui.helpers import make_server


def stretched(source: Run, path: Path, factor: float) -> Run:
    """A copy of ``source`` whose rows sit at ``factor`` times the steps: a longer (or a
    shorter) run with the same curves."""
    run = Run(shutil.copytree(source.path, path))
    for table in ("episodes", "evals"):
        csv = run.path / f"{table}.csv"
        rows = pd.read_csv(csv)
        rows["step"] = (rows["step"] * factor).astype(int)
        rows.to_csv(csv, index=False)
    return run


@pytest.fixture
def three(tiny_run: Run, tmp_path: Path) -> Iterator[tuple[LabApp, Run, Run, Run]]:
    """The lab on a runs folder with the tiny run, one ten times as long, one half as long."""
    runs = tmp_path / "runs"
    base = Run(shutil.copytree(tiny_run.path, runs / "base"))
    long, short = stretched(base, runs / "long", 10), stretched(base, runs / "short", 0.5)
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=runs, shipped_policy=runs / "x.pt")
    yield app, base, long, short
    app.close()
    server.stop()


def column(app: LabApp, plot: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of the series labelled ``label``, where it has values."""
    handle = getattr(app.curves, plot)
    labels = [s["label"] for s in handle.series]
    x, y = handle.data[0], handle.data[labels.index(label)]
    keep = ~np.isnan(y)
    return x[keep], y[keep]


def test_the_selected_runs_returns_and_success_rates(three) -> None:
    app, base, _, _ = three
    app.training.runs.value = base.id
    episodes = base.episodes().sort_values("step", kind="stable")
    assert app.curves.points == len(episodes) > 0
    lo, hi = app.curves.return_plot.scales["y"]["range"]  # pinned: the page never rescales
    assert lo <= episodes["return"].min() and episodes["return"].max() <= hi
    total = base.config.train.total_steps  # x too: from 0 to the run's end, as it grows
    assert app.curves.return_plot.scales["x"]["range"] == (0.0, total)
    assert app.curves.success_plot.scales["x"]["range"] == (0.0, total)
    steps, raw = column(app, "return_plot", "return")
    assert np.array_equal(steps, episodes["step"]) and np.array_equal(raw, episodes["return"])
    assert np.allclose(column(app, "return_plot", "smoothed")[1], smooth(raw, SMOOTHING))
    steps, success = column(app, "success_plot", "success")
    assert len(steps) == len(base.evals()) and ((success >= 0) & (success <= 1)).all()


def test_several_runs_overlay_each_over_its_whole_range(three) -> None:
    app, base, long, short = three
    app.training.runs.value = base.id
    # one checkbox per run, and one for their group (copies of one run: the same group)
    assert set(app.curves.compare) == {base.id, long.id, short.id, "group:tiny"}
    app.curves.compare[long.id].value = True
    app.curves.compare[short.id].value = True
    assert app.curves.compared == [long.id, short.id]
    labels = [s["label"] for s in app.curves.return_plot.series]
    assert labels == ["step", "return", "smoothed", long.id, short.id]
    for run in (long, short):
        episodes = run.episodes().sort_values("step", kind="stable")
        steps, line = column(app, "return_plot", run.id)
        assert np.array_equal(steps, episodes["step"])  # all of it, not cut to base's range
        assert np.allclose(line, smooth(episodes["return"].to_numpy(), SMOOTHING))
        steps, success = column(app, "success_plot", run.id)
        evals = run.evals()
        assert np.array_equal(steps, evals["step"]) and np.array_equal(
            success, evals["success_rate"]
        )
    assert column(app, "return_plot", long.id)[0].max() > 5 * base.episodes()["step"].max()
    assert app.curves.points == len(base.episodes())  # the selected run's dots are its own
    lo, hi = app.curves.return_plot.scales["y"]["range"]  # gaps: uPlot cannot autoscale
    finite = np.concatenate(app.curves.return_plot.data[1:])
    finite = finite[~np.isnan(finite)]
    assert lo < finite.min() and finite.max() < hi
    last = max(long.episodes()["step"].max(), long.evals()["step"].max())  # past its config's
    for plot in (app.curves.return_plot, app.curves.success_plot):  # x pinned, one for both
        assert plot.scales["x"]["range"] == (0.0, last)

    app.curves.compare[long.id].value = False
    labels = [s["label"] for s in app.curves.success_plot.series]
    assert labels == ["step", "success", short.id]
    assert len(app.curves.success_plot.data) == len(labels)


def test_the_y_range_holds_the_curves_in_round_numbers() -> None:
    assert y_range([np.array([-115.0, np.nan, 46.0])]) == (-150.0, 100.0)
    assert y_range([np.array([0.3, 0.31]), np.array([np.nan, 0.305])]) == pytest.approx(
        (0.295, 0.315)
    )
    assert y_range([np.array([1.0, 2.0])]) == (0.5, 2.5)  # no gaps: pinned all the same
    assert y_range([np.array([np.nan])]) is None  # nothing to show


def test_overlay_puts_each_curve_at_its_own_steps() -> None:
    x, a, b = overlay([(np.array([0.0, 2.0, 2.0]), [np.array([1.0, 2.0, 3.0])]),
                       (np.array([1.0, 2.0]), [np.array([10.0, 20.0])])])  # fmt: skip
    assert np.array_equal(x, [0, 1, 2, 2, 2])  # repeated steps all stay
    assert np.array_equal(a, [1, np.nan, 2, 3, np.nan], equal_nan=True)
    assert np.array_equal(b, [np.nan, 10, np.nan, np.nan, 20], equal_nan=True)


def test_train_metrics_smoothing_and_wall_clock_seconds(three) -> None:
    app, base, _, _ = three
    app.training.runs.value = base.id
    train = base.train_log()
    metrics = [c for c in train.columns if c not in ("step", "time_s")]
    assert set(metrics) <= set(app.curves.metric.options) and "critic_loss" in metrics
    app.curves.metric.value = "critic_loss"
    steps, raw = column(app, "train_plot", "critic_loss")
    assert np.array_equal(steps, train["step"]) and np.allclose(raw, train["critic_loss"])
    assert np.allclose(column(app, "train_plot", "smoothed")[1], smooth(raw, SMOOTHING))
    lo, hi = app.curves.train_plot.scales["y"]["range"]
    assert lo <= raw.min() and raw.max() <= hi

    app.curves.smoothing.value = 0.0  # no smoothing: the line is the values
    assert np.allclose(column(app, "return_plot", "smoothed")[1], base.episodes()["return"])

    app.curves.x_axis.value = "wall-clock s"
    seconds, _ = column(app, "train_plot", "critic_loss")
    assert np.allclose(seconds, train["time_s"])  # train.csv's own clock at its rows
    x, _ = column(app, "return_plot", "return")
    assert (np.diff(x) >= 0).all() and 0 < x.max() <= train["time_s"].max() * 1.5
    lo, hi = app.curves.return_plot.scales["x"]["range"]
    assert lo == 0 and x.max() <= hi < 10 * x.max()  # a round bound past the newest point
    assert app.curves.return_plot.series[0]["label"] == "seconds"


def test_a_group_shows_its_mean_and_95_band_and_the_settings_that_differ(
    tiny_run: Run, tmp_path: Path
) -> None:
    runs = tmp_path / "runs"
    seeds = [stretched(tiny_run, runs / f"g-s{k}", 1.0) for k in range(3)]
    for k, run in enumerate(seeds):  # three seeds: returns shifted by 10 per seed
        episodes = run.path / "episodes.csv"
        rows = pd.read_csv(episodes)
        rows["return"] += 10 * k
        rows.to_csv(episodes, index=False)
        meta = json.loads((run.path / "meta.json").read_text())
        meta["group"] = "g"
        (run.path / "meta.json").write_text(json.dumps(meta))
    other = Run(shutil.copytree(tiny_run.path, runs / "other"))
    config = (other.path / "config.toml").read_text()
    (other.path / "config.toml").write_text(config.replace("batch_size = 32", "batch_size = 64"))
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=runs, shipped_policy=runs / "x.pt")
    try:
        app.training.runs.value = other.id
        app.curves.compare["group:g"].value = True
        labels = [s["label"] for s in app.curves.return_plot.series]
        assert labels[-3:] == ["g", "g 95% low", "g 95% high"]
        x, mean = column(app, "return_plot", "g")
        low, high = (
            column(app, "return_plot", "g 95% low")[1],
            column(app, "return_plot", "g 95% high")[1],
        )
        assert len(x) == 100 and (low < mean).all() and (mean < high).all()
        smoothed = [
            smooth(r.episodes().sort_values("step", kind="stable")["return"].to_numpy(), SMOOTHING)
            for r in seeds
        ]
        assert mean[0] == pytest.approx(np.mean([s[0] for s in smoothed]), abs=1e-6)
        (band,) = app.curves.return_plot.bands
        assert band["series"] == (labels.index("g 95% high"), labels.index("g 95% low"))
        table = app.curves.settings_md.content
        assert "algo.batch_size" in table and "| 64 | 32 |" in table
        assert "train.seed" not in table  # the group's seeds (all 0 here) as one value
    finally:
        app.close()
        server.stop()
