"""The episode inspector: what the log records, the charts, the GIF."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lab.server import shipped_policy
from lab.sim import ROBOTS
from lab.ui.app import LabApp
from lab.ui.episode_gif import render_gif
from lab.ui.inspector import chart_image, describe, scan_image
from tests.ui.conftest import running_lab
from tests.ui.helpers import Straight, wait_for


@pytest.fixture
def shipped_app(tmp_path: Path) -> Iterator[LabApp]:
    with running_lab(tmp_path / "runs", shipped_policy("default").path) as app:
        app.doc.set_random_start_goal(False)
        app.start(play=False)
        yield app


def finish_episode(app: LabApp, limit: int = 600) -> None:
    app.player.reset_episode()
    for _ in range(limit):
        before = app.inspector.log.last
        app.player.step_once()
        if app.inspector.log.last is not before:
            return
    raise AssertionError("no episode finished")


def test_the_log_records_velocities_terms_and_return(shipped_app) -> None:
    app = shipped_app
    finish_episode(app)
    ep = app.inspector.log.last
    assert ep is not None and ep.outcome == "goal"
    assert len(ep.poses) == len(ep.ranges) == ep.steps + 1
    assert ep.poses[0] == pytest.approx((-1.0, 0.0, 0.0))  # the thesis start
    burger = ROBOTS["burger"]
    assert all(0.0 <= v <= burger.v_max + 1e-9 for v in ep.v)
    assert all(abs(w) <= burger.w_max + 1e-9 for w in ep.w)
    terms = np.array(list(ep.terms.values()))  # weight × term: they add up to the reward
    np.testing.assert_allclose(terms.sum(axis=0), ep.rewards, atol=1e-9)
    assert ep.returns()[-1] == pytest.approx(sum(ep.rewards))
    assert ep.terms["goal"][-1] == 100.0 and "Last episode: **goal**" in describe(ep)


def test_straight_ahead_is_full_speed_and_edits_mid_episode_are_drawn(app: LabApp) -> None:
    app.player.set_policy(Straight(), "straight")
    app.player.reset_episode()
    app.player.step_once()
    app.doc.place("obstacle:0", 0.0, -1.5, 0.0)  # an edit mid-episode
    for _ in range(400):
        if app.inspector.log.last is not None:
            break
        app.player.step_once()
    ep = app.inspector.log.last
    assert ep is not None and ep.outcome in ("collision", "timeout")
    assert ep.v[0] == pytest.approx(ROBOTS["burger"].v_max) and ep.w[0] == 0.0
    assert [first for first, _ in ep.obstacles] == [0, 2]  # seen by the step after the edit
    assert ep.obstacles_at(5)[0]["y"] == pytest.approx(-1.5)
    gif = Image.open(io.BytesIO(render_gif(ep)))
    assert gif.format == "GIF" and gif.n_frames == ep.steps + 1
    assert gif.info["duration"] == 100  # dt 0.1 s: real time


def test_charts_and_scan_are_drawn_when_shown(shipped_app) -> None:
    app = shipped_app
    for _ in range(20):
        app.player.step_once()
    panel = app.inspector
    panel.show.value = True
    wait_for(lambda: panel.charts_drawn >= 1, 30, "the charts")
    assert panel.charts.visible and panel.charts.image.shape[2] == 3
    ep, _ = panel.log.snapshot()
    assert ep is not None and ep.steps == 20
    chart = chart_image(ep)
    scan = scan_image(ep)
    assert chart.shape[0] > 300 and scan.shape[0] > 200
    assert len(np.unique(chart.reshape(-1, 3), axis=0)) > 20  # lines, not a blank image
    panel.show.value = False
    assert not panel.charts.visible


def test_download_needs_a_finished_episode(app: LabApp) -> None:
    with pytest.raises(ValueError, match=r"Download: no episode has finished yet"):
        app.inspector.gif()
    assert app.inspector.download.disabled
