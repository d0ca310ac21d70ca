"""Viewer basics: keyboard shortcuts (space, s, r, t) and the top-down view, sent the way a
page sends them (viser's command-trigger message, the View buttons)."""

from __future__ import annotations

import math

import pytest

from lab.ui.app import LabApp
from lab.ui.camera import PANEL_PX, top_down
from tests.ui.helpers import Seeker, wait_for
from tests.ui.wire import WireClient


@pytest.fixture
def page(app: LabApp):
    app.player.set_policy(Seeker(), "seeker")
    app.start(play=False)
    with WireClient(f"http://127.0.0.1:{app.server.get_port()}") as client:
        wait_for(lambda: app.server.get_clients(), 10, "the page to register")
        client.wait_for(lambda: len(client.commands) >= 4, 10, "the shortcuts")
        yield client


def test_space_s_and_r_play_pause_step_and_reset(app: LabApp, page: WireClient) -> None:
    assert not app.player.playing
    page.press("Play / pause")  # space
    page.wait_for(lambda: app.player.playing, 10, "space to play")
    page.press("Play / pause")
    page.wait_for(lambda: not app.player.playing, 10, "space to pause")
    step = app.player.step
    page.press("Step once")  # s
    page.wait_for(lambda: app.player.step == step + 1, 10, "s to step once")
    page.press("New episode")  # r
    page.wait_for(lambda: app.player.step == 0, 10, "r to start a new episode")
    assert not app.player.playing


def test_top_down_shows_the_whole_arena_from_above(app: LabApp, page: WireClient) -> None:
    page.pump(0.3)
    page.camera.clear()  # (the opening view, sent when the page connected)
    page.press("Top-down view")  # t
    page.wait_for(lambda: "Position" in page.camera, 10, "the camera to move")
    x, y, z = page.camera["Position"]["position"]
    tx, ty, tz = page.camera["LookAt"]["look_at"]
    assert z > 2.0 and tz == 0.0 and math.hypot(x - tx, y - ty) < 1e-2 * z  # from above
    page.camera.clear()
    app.playback.camera.value = "Angled"  # the View buttons: back to the opening view
    page.wait_for(lambda: "Position" in page.camera, 10, "the camera to move back")
    assert page.camera["Position"]["position"][2] < z


def test_the_top_down_view_fits_the_arena_beside_the_panel() -> None:
    fov, w, h = 1.0, 960, 600
    view = top_down(4.0, 4.0, fov, w, h)
    x, _, z = view["position"]
    focal = h / 2 / math.tan(fov / 2)
    half = 2.0 * focal / z  # the arena's half-size in pixels, seen from z
    centre = w / 2 - x * focal / z  # where the arena's centre lands on the screen
    assert centre - half >= 0 and centre + half <= w - PANEL_PX  # left of the panel
    assert h / 2 - half >= 0 and h / 2 + half <= h
