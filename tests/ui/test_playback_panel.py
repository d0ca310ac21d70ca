"""The Playback folder, driven without a browser: play / pause / step / reset, the speed, the
outcome counters."""

from __future__ import annotations

import time

from lab.ui.app import LabApp
from tests.ui.helpers import Seeker, node, wait_for


def press(app: LabApp, button: str) -> None:
    """Click one of Play, Pause, Step, Reset."""
    app.playback.transport.value = button


def steps_in(app: LabApp, seconds: float) -> int:
    """Env steps the playing robot takes in ``seconds`` of wall time."""
    before = app.player.step
    time.sleep(seconds)
    return app.player.step - before


def test_play_pause_step_and_reset_drive_the_player(app: LabApp) -> None:
    app.player.set_policy(Seeker(), "seeker")
    app.start(play=False)
    press(app, "Play")
    wait_for(lambda: app.player.step >= 3, 10, "the robot to drive")
    assert "playing at 1×" in app.playback.counts_md.content
    press(app, "Pause")
    time.sleep(0.1)  # a frame being drawn as the button came
    paused_at = app.player.step
    assert steps_in(app, 0.4) == 0 and "paused" in app.playback.counts_md.content
    press(app, "Step")
    assert app.player.step == paused_at + 1
    press(app, "Step")
    assert app.player.step == paused_at + 2
    assert f"episode step {paused_at + 2}" in app.playback.counts_md.content
    pose = app.player.env.pose
    press(app, "Reset")
    assert app.player.step == 0 and app.player.env.pose != pose  # a new episode, elsewhere


def test_the_speed_setting_makes_playback_faster(app: LabApp) -> None:
    """With no policy the robot stands still, so no episode ends while this measures."""
    app.start(play=True)
    wait_for(lambda: app.player.step > 0, 10, "playback")
    slow = steps_in(app, 1.0)
    app.playback.speed.value = 5.0
    assert app.player.speed == 5.0
    fast = steps_in(app, 1.0)
    assert 5 <= slow <= 15, slow  # 1×: the 0.1 s control period in real time
    assert fast >= 3 * slow, (slow, fast)


def test_a_timeout_is_counted_and_reset_counters_zeroes_the_counts(app: LabApp) -> None:
    app.player.set_policy(None, "none", {"max_episode_steps": 8})  # stands still: times out
    for _ in range(8):
        press(app, "Step")
    assert app.player.counts == {"goal": 0, "collision": 0, "timeout": 1}
    assert "timeout **1**" in app.playback.counts_md.content
    assert node(app, "/world/outcome").text == "TIMEOUT"
    app.playback.reset_counts.value = True
    assert app.player.counts == {"goal": 0, "collision": 0, "timeout": 0}
    assert "timeout **0**" in app.playback.counts_md.content
