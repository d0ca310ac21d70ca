"""Frame pacing: playback sends a frame of motion only once every open tab has drawn the
last one, and the rate it shows is the rate the slowest tab draws at."""

from __future__ import annotations

import time

import pytest

from lab.ui.app import LabApp
from lab.ui.pacing import ACK_TIMEOUT_S
from tests.ui.helpers import Seeker, wait_for
from tests.ui.wire import WireClient


def frames_drawn(app: LabApp, monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """When the app drew each frame from now on (the robot's node updates)."""
    times: list[float] = []
    draw = app.view.draw_robot

    def counted(*args: object, **kwargs: object) -> None:
        times.append(time.monotonic())
        draw(*args, **kwargs)

    monkeypatch.setattr(app.view, "draw_robot", counted)
    return times


def test_a_tab_that_does_not_draw_holds_frames_back(
    app: LabApp, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = f"http://127.0.0.1:{app.server.get_port()}"
    app.player.set_policy(Seeker(), "seeker")
    app.start()
    with WireClient(url, acknowledges=False) as page:
        wait_for(lambda: app.server.get_clients(), 10, "the tab to register")
        page.pump(0.5)
        drawn = frames_drawn(app, monkeypatch)
        page.pump(3.0)  # it receives frames but never says it drew one
        assert len(drawn) <= 3.0 / ACK_TIMEOUT_S + 2  # one a second, not 30
        assert app.pacer.rate == 0.0
        assert "drawn 0 fps" in (app.playback.poll(), app.playback.counts_md.content)[1]


def test_a_tab_that_draws_gets_every_frame_and_its_rate_is_shown(
    app: LabApp, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = f"http://127.0.0.1:{app.server.get_port()}"
    app.player.set_policy(Seeker(), "seeker")
    app.start()
    with WireClient(url) as page:
        wait_for(lambda: app.server.get_clients(), 10, "the tab to register")
        page.pump(0.5)
        drawn = frames_drawn(app, monkeypatch)
        page.pump(3.0)
        assert len(drawn) >= 3.0 * 10  # the playback's 30 Hz, as a loaded machine allows
        assert page.acks >= 3.0 * 10
        assert app.pacer.rate >= 10.0
        app.playback.poll()
        shown = app.playback.counts_md.content.rpartition("drawn ")[2]
        assert float(shown.split()[0]) >= 10.0
