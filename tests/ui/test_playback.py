"""The playback thread: real-time frame rate, outcomes, live world edits, the goal it shows."""

from __future__ import annotations

import contextlib
import itertools
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from lab.sim import World
from lab.ui.app import LabApp
from lab.ui.playback import Frame, Player
from tests.ui.helpers import Seeker, Straight, node


def test_view_updates_at_20_hz_or_more_while_playing_each_frame_in_one_batch(
    app: LabApp, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Timed on the app's own drawing path (the scene updates of every frame, handed to
    viser), and each frame's robot and trail updates go out in one ``server.atomic()`` block
    of their own."""
    current = threading.local()  # the atomic block open on this thread
    numbers = itertools.count(1)
    atomic = app.server.atomic

    @contextlib.contextmanager
    def numbered() -> Iterator[None]:
        outer = getattr(current, "block", None)
        current.block = outer or next(numbers)  # viser merges nested blocks into the outer one
        try:
            with atomic():
                yield
        finally:
            current.block = outer

    calls: list[tuple[str, float, int | None]] = []  # (what, when, in which block)

    def spy(name: str) -> None:
        draw = getattr(app.view, name)

        def drawn(*args: object, **kwargs: object) -> None:
            calls.append((name, time.monotonic(), getattr(current, "block", None)))
            draw(*args, **kwargs)

        monkeypatch.setattr(app.view, name, drawn)

    monkeypatch.setattr(app.server, "atomic", numbered)
    spy("draw_robot")
    spy("trail_add")
    app.player.set_policy(Seeker(), "seeker")
    app.start()
    time.sleep(1.5)
    app.player.pause()
    time.sleep(0.2)  # let the frame being drawn finish
    robot = [(t, block) for name, t, block in calls if name == "draw_robot"]
    trail = [block for name, _, block in calls if name == "trail_add"]
    rate = (len(robot) - 1) / (robot[-1][0] - robot[0][0])
    assert rate >= 20.0, f"{rate:.1f} Hz"
    assert len(robot) >= 30
    assert all(block is not None for _, block in robot), "a frame drawn outside server.atomic()"
    assert [block for _, block in robot] == trail, "a frame's robot and trail in two batches"
    assert len({block for _, block in robot}) == len(robot), "two frames in one batch"


class Circler:
    """Full speed on a tight left turn: the robot moves and turns in every step."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.array([1.0, 1.0], dtype=np.float32)


def test_every_frame_draws_the_rays_from_the_robot_to_where_the_scan_hit(app: LabApp) -> None:
    """Frames between two steps draw the robot part of the way to its next pose: its rays
    must still start at the robot as drawn and end where the last step's beams hit (inside
    the walls), in the same batch, at 1x and at 10x (several steps per frame)."""
    gaps: list[float] = []  # how far each frame's robot is drawn from its scan's pose
    errors: list[tuple[float, float, float]] = []  # (from the robot, from the hit, past a wall)
    render = app.player._render
    env = app.player.env.unwrapped
    half = np.array([env.world.arena.width, env.world.arena.height]) / 2

    def checking(frame: Frame) -> None:  # runs on the playback thread, which holds its lock
        render(frame)
        rays = node(app, "/rays").points
        robot = node(app, "/robot").batched_positions[0]
        x, y, yaw = env.pose  # the step whose scan this frame shows
        ranges = np.asarray(app.player._info["ranges"], dtype=np.float64)
        angles = np.asarray(env.beam_angles) + yaw
        hits = np.stack([x + ranges * np.cos(angles), y + ranges * np.sin(angles)], axis=1)
        errors.append(
            (
                float(np.abs(rays[:, 0, :2] - robot[:2]).max()),
                float(np.abs(rays[:, 1, :2] - hits).max()),
                float((np.abs(rays[:, 1, :2]) - half).max()),
            )
        )
        gaps.append(float(np.hypot(frame.pose[0] - x, frame.pose[1] - y)))

    app.player._render = checking
    app.player.set_policy(Circler(), "circler")
    app.start()
    for speed in (1.0, 10.0):
        app.player.set_speed(speed)
        time.sleep(1.5)
    app.player.pause()
    time.sleep(0.2)
    assert len(errors) > 30 and max(gaps) > 0.005  # frames between steps among them
    from_robot, from_hit, past_wall = np.max(errors, axis=0)
    assert from_robot < 1e-5 and from_hit < 1e-4 and past_wall < 1e-3, errors


def test_a_policy_that_drives_into_a_wall_is_counted_as_a_collision() -> None:
    outcomes: list[str] = []
    player = Player(
        World.preset("empty"),
        render=lambda f: f.outcome and outcomes.append(f.outcome),
        env_kwargs={"max_episode_steps": 400},
    )
    player.set_policy(Straight(), "straight")
    player.set_speed(10.0)
    try:
        player.start()
        player.play()
        deadline = time.monotonic() + 8.0
        while not outcomes and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        player.close()
    assert outcomes and set(outcomes) == {"collision"}
    assert player.counts["collision"] >= 1 and player.counts["goal"] == 0
    player.reset_counts()
    assert sum(player.counts.values()) == 0


def test_the_seeker_reaches_fixed_goals_and_the_frame_shows_them() -> None:
    world = World.from_dict(
        {
            **World.preset("empty").to_dict(),
            "start": {"x": -1, "y": 0, "yaw": 0},
            "goal": {"x": 1, "y": 1},
        }
    )
    frames: list[Frame] = []
    player = Player(world, render=frames.append)
    player.set_policy(Seeker(), "seeker")
    player.reset_episode()
    first = frames[-1]
    assert first.new_episode and first.start == {"x": -1.0, "y": 0.0, "yaw": 0.0}
    assert first.goal == pytest.approx({"x": 1.0, "y": 1.0}, abs=1e-4)
    for _ in range(200):
        player.step_once()
        if frames[-1].outcome:
            break
    assert frames[-1].outcome == "goal" and player.counts["goal"] == 1


@pytest.mark.parametrize("previous_action", [True, False])
def test_the_frame_shows_the_episodes_goal_whatever_the_observation_holds(
    previous_action: bool,
) -> None:
    frames: list[Frame] = []
    player = Player(
        World.preset("cluttered"),
        render=frames.append,
        env_kwargs={"previous_action": previous_action},  # False: obs n + 3, not n + 5
    )
    for _ in range(3):
        player.reset_episode()  # sampled goals
        gx, gy = player.env.goal
        assert frames[-1].new_episode
        assert frames[-1].goal == pytest.approx({"x": gx, "y": gy})


def test_moving_the_goal_after_a_crash_starts_afresh_instead_of_failing() -> None:
    data = {**World.preset("empty").to_dict(), "start": {"x": 1.4, "y": 0, "yaw": 0}}
    player = Player(World.from_dict({**data, "goal": {"x": -1, "y": 1}}), render=lambda f: None)
    player.set_policy(Straight(), "straight")
    while player.counts["collision"] == 0:  # into the east wall, where it stays
        player.step_once()
    player.set_world(World.from_dict({**data, "goal": {"x": -1, "y": -1}}))
    assert player.step == 0 and player.env.pose == (1.4, 0.0, 0.0)  # from the world's start
    assert player.env.goal == (-1.0, -1.0)
    player.step_once()


def test_editing_the_world_mid_episode_keeps_the_robot_in_place() -> None:
    player = Player(World.preset("cluttered"), render=lambda f: None)
    player.set_policy(Seeker(), "seeker")
    for _ in range(5):
        player.step_once()
    pose = player.env.pose
    data = player.env.world.to_dict()
    data["obstacles"] = data["obstacles"][:1]
    player.set_world(World.from_dict(data))
    assert player.env.pose == pose
    assert len(player.env.world.obstacles) == 1


def test_the_frame_draws_the_settings_of_the_env_it_drives() -> None:
    """Goal disc, LiDAR limits and the clock come from the driving env's NavSpec."""
    frames: list[Frame] = []
    player = Player(
        World.preset("empty"),
        render=frames.append,
        env_kwargs={"goal_radius": 0.45, "lidar_range": (0.2, 2.5), "dt": 0.2},
    )
    player.step_once()
    assert (frames[-1].goal_radius, frames[-1].range_limits) == (0.45, (0.2, 2.5))
    assert player.nav_spec.dt == 0.2 and player.nav_spec == player.env.nav_spec
