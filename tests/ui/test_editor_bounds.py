"""The editor keeps the world inside its walls: drags stop at the walls, clicks outside add
nothing, and size edits that break the world are refused naming the field.

Drags go through viser's own gizmo message handlers (tests/ui/helpers.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import viser

from lab.sim import ROBOTS
from lab.ui.app import LabApp
from lab.ui.bounds import clamp_robot
from tests.ui.helpers import Straight, browser_drag, gizmo_xy

HW, HH = 3.7 / 2, 3.85 / 2  # the presets' arena: walls at |x| = HW, |y| = HH


def floor_click(app: LabApp, x: float, y: float) -> None:
    """A click on the floor at (x, y), seen from straight above, to every scene click handler."""
    event = viser.SceneClickEvent(
        client=None, client_id=0, ray_origin=(x, y, 5.0), ray_direction=(0.0, 0.0, -1.0),
        screen_pos=(0.5, 0.5), modifier=None,
    )  # fmt: skip
    for entry in app.server.scene._scene_pointer_cb:
        if entry.event_type == "click":
            entry.callback(event)


def test_an_obstacle_dragged_past_a_wall_stops_there_and_the_gizmo_snaps_back(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    before = app.doc.data["obstacles"][2]
    assert before["kind"] == "circle" and "velocity" not in before
    app.editor.select("obstacle:2")
    browser_drag(app, [(1.0, -0.3), (4.0, -0.4), (9.0, -0.5)])
    moved = app.player.env.world.obstacles[2]
    assert (moved.x, moved.y) == pytest.approx((HW, -0.5), abs=1e-5)  # its centre on the wall
    assert gizmo_xy(app) == pytest.approx((HW, -0.5), abs=1e-5)  # the view agrees
    assert not notes
    app.editor.undo_button.value = True
    assert app.doc.data["obstacles"][2] == before  # still one undo step


def test_the_start_and_the_goal_keep_the_driving_robot_inside(app: LabApp) -> None:
    burger, waffle = ROBOTS["burger"].radius, ROBOTS["waffle_pi"].radius
    app.editor.random_start_goal.value = False
    app.editor.select("start")
    app.player.set_policy(Straight(), "waffle", {"robot": "waffle_pi"})  # as a checkpoint would
    browser_drag(app, [(1.5, -1.5), (7.0, -8.0)])
    start = app.doc.data["start"]
    assert (start["x"], start["y"]) == pytest.approx((HW - waffle, -HH + waffle), abs=1e-5)

    app.player.set_policy(None, "none", {})  # back to the env's default robot, the burger
    assert app.player.robot_radius == burger
    browser_drag(app, [(-1.5, 1.5), (-7.0, 8.0)], yaw=0.5)
    start = app.doc.data["start"]
    corner = (-HW + burger, HH - burger)  # the burger's footprint touches both walls
    assert (start["x"], start["y"]) == pytest.approx(corner, abs=1e-5)
    assert start["yaw"] == pytest.approx(0.5)
    assert gizmo_xy(app) == pytest.approx(corner, abs=1e-5)

    app.editor.select("goal")  # the robot must fit at the goal too, or no episode starts
    browser_drag(app, [(0.2, -1.0), (0.3, -30.0)])
    assert app.doc.data["goal"] == pytest.approx({"x": 0.3, "y": -HH + burger}, abs=1e-5)
    assert gizmo_xy(app) == pytest.approx((0.3, -HH + burger), abs=1e-5)


def test_with_no_robot_known_the_start_keeps_the_largest_preset_inside() -> None:
    arena, largest = {"width": 3.7, "height": 3.85}, ROBOTS["waffle_pi"].radius
    assert clamp_robot(arena, 9.0, -9.0) == pytest.approx((HW - largest, -HH + largest), abs=1e-5)
    assert clamp_robot(arena, 9.0, -9.0, robot_radius=0.1) == pytest.approx((HW - 0.1, -HH + 0.1))


def test_a_moving_obstacle_is_kept_wholly_inside(app: LabApp, notes: list[tuple[str, str]]) -> None:
    app.editor.preset.value = "moving"
    ob = app.doc.data["obstacles"][4]
    assert ob["kind"] == "circle" and ob["velocity"]
    app.editor.select("obstacle:4")
    browser_drag(app, [(-1.5, 1.5), (-6.0, 6.0)])
    r = ob["radius"]
    moved = app.doc.data["obstacles"][4]
    assert (moved["x"], moved["y"]) == pytest.approx((-HW + r, HH - r), abs=1e-5)
    assert gizmo_xy(app) == pytest.approx((-HW + r, HH - r), abs=1e-5)
    assert not notes  # clamped, not refused

    box = app.doc.data["obstacles"][5]  # a turned moving box: its corners stay inside
    app.editor.select("obstacle:5")
    browser_drag(app, [(1.5, 0.0), (5.0, 0.0)], yaw=0.7)
    corners = np.array(app.player.env.world.obstacles[5].vertices())
    assert box["kind"] == "box" and corners[:, 0].max() == pytest.approx(HW, abs=1e-5)
    assert not notes


def test_a_click_outside_the_arena_adds_nothing_and_the_next_click_inside_does(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    n = len(app.doc.data["obstacles"])
    app.editor.add_buttons.value = "Add circle"
    floor_click(app, 2.5, 0.0)
    assert len(app.doc.data["obstacles"]) == n
    assert notes and "outside the arena" in notes[-1][1] and "1.85" in notes[-1][1]
    floor_click(app, 1.5, 0.0)  # still armed
    added = app.doc.data["obstacles"][n]
    assert (added["kind"], added["x"], added["y"]) == ("circle", 1.5, 0.0)
    assert app.editor.selected == f"obstacle:{n}" and app.editor.armed is None


def test_a_size_that_breaks_the_world_is_refused_naming_the_field(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app.editor.preset.value = "moving"
    before = app.doc.data
    app.editor.select("obstacle:4")  # a moving circle, r = 0.15 at (-1.2, 1.2)
    radius = app.editor.size_inputs["radius"]
    radius.value = 1.0  # it would reach through the wall, which a moving obstacle may not
    assert "obstacles[4].radius" in notes[-1][1] and "inside" in notes[-1][1]
    assert app.doc.data == before and radius.value == 0.15
    radius.value = float("nan")
    assert "obstacles[4].radius" in notes[-1][1] and app.doc.data == before
    app.editor.select("obstacle:0")  # a fixed box
    app.editor.size_inputs["width"].value = 0.0
    assert "obstacles[0].width" in notes[-1][1] and app.doc.data == before
