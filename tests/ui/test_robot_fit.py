"""A robot that does not fit the world's fixed start (or goal) never breaks playback.

Loading a checkpoint whose robot does not fit is refused, and so is an edit that leaves no room
for the robot that drives: the player, the panel and the world stay exactly as they were, and
the user is told which start, which robot and what to do. The burger (radius 0.105 m) fits
0.15 m from a wall or an obstacle; the waffle_pi (0.19 m) does not.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from lab.server import Run, load_checkpoint
from lab.sim import ROBOTS, World
from lab.ui.app import LabApp
from lab.ui.playback import Player
from tests.ui.helpers import Seeker, Straight, browser_drag, gizmo_xy, make_server

HW = 3.7 / 2  # the arena's walls at |x| = HW
ARENA = {"width": 3.7, "height": 3.85}
CIRCLE = {"kind": "circle", "x": 1.0, "y": -1.0, "radius": 0.1}
#: Fits the burger, not the waffle_pi: 0.15 m from the west wall.
TIGHT = World.from_dict(
    {
        "arena": ARENA,
        "obstacles": [CIRCLE],
        "start": {"x": -HW + 0.15, "y": 0.0, "yaw": 0.0},
        "goal": {"x": 1.0, "y": 1.0},
    }
)
#: Room for either robot: the start in the open, 0.5 m from the circle.
ROOMY = World.from_dict({**TIGHT.to_dict(), "start": {"x": 0.5, "y": -1.0, "yaw": 0.0}})
WAFFLE = {"robot": "waffle_pi"}


def assert_tells_what_to_do(body: str, field: str = "start") -> None:
    """The message names the field, the robot and its radius, and the two ways out."""
    assert body.startswith(field) or f": {field}: " in body, body
    assert "waffle_pi" in body and "0.19 m" in body, body
    assert f"move the {field}" in body and "random start/goal" in body, body


def test_a_robot_that_does_not_fit_the_fixed_start_is_refused_and_playback_goes_on() -> None:
    player = Player(TIGHT, render=lambda f: None)
    seeker = Seeker()
    player.set_policy(seeker, "seeker")
    for _ in range(3):
        player.step_once()
    env, pose, step = player.env, player.env.pose, player.step
    with pytest.raises(ValueError) as refused:
        player.set_policy(Straight(), "waffle", WAFFLE)  # as a waffle_pi checkpoint would
    assert_tells_what_to_do(str(refused.value))
    assert player.policy is seeker and player.policy_name == "seeker"
    assert player.env is env and player.env.pose == pose and player.step == step
    assert player.robot_radius == ROBOTS["burger"].radius
    player.step_once()  # still drives the same episode (no ResetNeeded)
    assert player.step == step + 1

    player.set_world(ROOMY)  # once the start has room, the same load goes through
    player.set_policy(Straight(), "waffle", WAFFLE)
    assert player.robot_radius == ROBOTS["waffle_pi"].radius and player.step == 0
    player.step_once()


@pytest.fixture
def tight_app(tiny_run: Run, tmp_path: Path) -> Iterator[tuple[LabApp, Run]]:
    """The lab on the tight world, on a copy of the tiny (burger) run."""
    run = Run(shutil.copytree(tiny_run.path, tmp_path / "runs" / "tight"))
    server = make_server()
    app = LabApp(server, TIGHT, runs_dir=run.path.parent, shipped_policy=tmp_path / "x")
    yield app, run
    app.close()
    server.stop()


def add_waffle_checkpoint(run: Run, step: int) -> Path:
    """The run's newest checkpoint, as if it had been trained on the waffle_pi."""
    state = load_checkpoint(run.latest_checkpoint())
    state["config"]["robot"]["preset"] = "waffle_pi"
    path = run.checkpoint_dir / f"step_{step}.pt"
    torch.save(state, path)
    return path


def test_loading_a_waffle_checkpoint_at_a_tight_start_keeps_the_previous_one_driving(
    tight_app: tuple[LabApp, Run], notes: list[tuple[str, str]]
) -> None:
    app, run = tight_app
    app.training.runs.value = run.id
    driving, policy = app.player.policy_name, app.player.policy
    assert driving.endswith("step_600.pt")
    shown, env = app.policy.driving_md.content, app.player.env

    add_waffle_checkpoint(run, 800)  # training goes on; "Follow latest" picks it up
    app.policy.poll()
    assert notes and "step_800.pt" in notes[-1][1] and "step_600.pt" in notes[-1][1]
    assert_tells_what_to_do(notes[-1][1])
    assert app.player.policy is policy and app.player.policy_name == driving
    assert app.player.env is env and app.player.robot_radius == ROBOTS["burger"].radius
    assert app.policy.driving_md.content == shown
    assert app.policy.slider.value == 600  # back on the checkpoint that drives
    app.player.step_once()  # playback is not broken

    n = len(notes)
    app.policy.slider.value = 800  # choosing it by hand is refused the same way
    assert len(notes) == n + 1 and "step_800.pt" in notes[-1][1]
    assert app.player.policy is policy and app.policy.slider.value == 600

    app.editor.random_start_goal.value = True  # one of the two ways out the message names
    app.policy.slider.value = 800
    assert app.player.policy_name.endswith("step_800.pt")
    assert app.player.robot_radius == ROBOTS["waffle_pi"].radius
    assert len(notes) == n + 1


@pytest.fixture
def waffle_app(app: LabApp) -> LabApp:
    """The lab on the roomy world with a waffle_pi policy driving (as a checkpoint would)."""
    app.doc.load(ROOMY)
    app.player.set_policy(Straight(), "waffle", WAFFLE)
    return app


def test_dragging_the_start_where_the_driving_robot_does_not_fit_is_refused(
    waffle_app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app = waffle_app
    before = app.doc.data
    app.editor.select("start")
    browser_drag(app, [(0.6, -1.0), (1.0 - 0.25, -1.0)])  # 0.15 m from the circle
    assert notes and notes[-1][0] == "Drag"
    assert_tells_what_to_do(notes[-1][1])
    start = app.doc.data["start"]
    assert (start["x"], start["y"]) == pytest.approx((0.6, -1.0))  # the last update that fitted
    assert gizmo_xy(app) == pytest.approx((0.6, -1.0))
    assert app.player.env.world.start == World.from_dict(app.doc.data).start

    app.editor.undo_button.value = True
    assert app.doc.data == before


def test_growing_an_obstacle_over_the_start_is_refused_naming_both(
    waffle_app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app = waffle_app
    before = app.doc.data
    app.editor.select("obstacle:0")
    radius = app.editor.size_inputs["radius"]
    radius.value = 0.35  # its edge 0.15 m from the start
    assert notes and notes[-1][1].startswith("obstacles[0].radius: 0.35 is not allowed")
    assert_tells_what_to_do(notes[-1][1])
    assert app.doc.data == before and radius.value == 0.1
    assert app.player.env.world.obstacles[0].radius == 0.1
    app.player.set_policy(Straight(), "burger", {})  # the burger fits there
    radius.value = 0.35
    assert app.doc.data["obstacles"][0]["radius"] == 0.35


def test_an_undo_the_driving_robot_does_not_fit_is_refused_and_kept(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app.doc.load(TIGHT)
    app.doc.load(ROOMY)  # the burger drives: both fit
    app.player.set_policy(Straight(), "waffle", WAFFLE)
    app.editor.undo_button.value = True  # back to TIGHT: the waffle_pi does not fit
    assert_tells_what_to_do(notes[-1][1])
    assert app.doc.world.start == ROOMY.start and app.doc.can_undo
    app.player.set_policy(Straight(), "burger", {})
    app.editor.undo_button.value = True  # the undo step was not lost
    assert app.doc.world.start == TIGHT.start


def test_turning_random_start_goal_off_where_the_robot_does_not_fit_is_refused(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app.doc.load(TIGHT)
    assert not app.editor.random_start_goal.value  # the box follows the world
    app.editor.random_start_goal.value = True
    app.player.set_policy(Straight(), "waffle", WAFFLE)
    app.editor.random_start_goal.value = False  # would bring back the tight start
    assert_tells_what_to_do(notes[-1][1])
    assert app.doc.data["start"] is None and app.editor.random_start_goal.value
    app.player.set_policy(Straight(), "burger", {})
    app.editor.undo_button.value = True  # undoing the toggle brings the pair back: unticked
    assert app.doc.world.start == TIGHT.start and not app.editor.random_start_goal.value


def test_the_goal_keeps_the_driving_robot_inside_the_walls(app: LabApp) -> None:
    app.doc.load(ROOMY)
    app.player.set_policy(Straight(), "waffle", WAFFLE)
    app.editor.select("goal")
    browser_drag(app, [(1.0, 1.5), (1.2, 9.0)])  # the robot must be able to stand at the goal
    waffle = ROBOTS["waffle_pi"].radius
    assert app.doc.data["goal"] == pytest.approx({"x": 1.2, "y": 3.85 / 2 - waffle}, abs=1e-5)
    app.player.reset_episode()  # a new episode starts with that goal
