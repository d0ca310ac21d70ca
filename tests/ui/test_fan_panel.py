"""The trajectory fan panel: paths drawn by outcome, jitter and stochastic modes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from lab.server import shipped_policy
from lab.ui.app import LabApp
from lab.ui.fan_panel import PATH_COLORS, fan_segments
from tests.ui.conftest import running_lab
from tests.ui.helpers import Seeker, node, wait_for


@pytest.fixture
def shipped_app(tmp_path: Path) -> Iterator[LabApp]:
    with running_lab(tmp_path / "runs", shipped_policy("default").path) as app:
        app.start(play=False)
        app.doc.set_random_start_goal(False)
        yield app


def test_the_fan_draws_one_coloured_path_per_rollout(shipped_app) -> None:
    app, panel = shipped_app, shipped_app.fan
    panel.rollouts.value = 6
    panel.show.value = True
    wait_for(lambda: panel.fans_drawn >= 1, 60, "the fan")
    fan = panel.fan
    assert fan is not None and len(fan.starts) == 6
    assert fan.starts[0] == {"x": -1.0, "y": 0.0, "yaw": 0.0}  # the thesis start, then jitter
    lines = node(app, "/stress/fan")
    assert lines.visible and len(lines.points) == int(fan.runs.steps.sum())
    segs, colors = fan_segments(fan)
    np.testing.assert_array_equal(lines.points, segs)
    first = tuple(colors[0, 0])
    assert first == PATH_COLORS[int(fan.runs.outcome[0])]
    assert "6 rollouts (jittered starts)" in panel.status_md.content

    drawn = panel.fans_drawn
    panel._on_redraw(None)  # "New draw"
    wait_for(lambda: panel.fans_drawn > drawn, 60, "a new draw")
    assert panel.fan.starts[1] != fan.starts[1]

    panel.mode.value = "Stochastic"
    wait_for(lambda: "sampled actions" in panel.status_md.content, 60, "the stochastic fan")
    assert all(s == {"x": -1.0, "y": 0.0, "yaw": 0.0} for s in panel.fan.starts)
    panel.show.value = False
    assert not lines.visible or not node(app, "/stress/fan").visible


def test_stochastic_needs_a_checkpoint(app) -> None:
    app.player.set_policy(Seeker(), "seeker")
    app.fan.mode.value = "Stochastic"
    app.fan.show.value = True
    assert "needs a checkpoint" in app.fan.status_md.content
