"""The editor's number fields (x, y, yaw, a wall's length, sizes), cancelling an armed "Add",
a click on an obstacle while armed, and no growing through the outer wall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import World
from lab.ui.app import LabApp
from lab.ui.picking import obstacle_hit
from tests.ui.test_editor_bounds import floor_click

WORLD = {
    "version": 1,
    "name": "fields",
    "arena": {"width": 4.0, "height": 4.0},
    "start": {"x": -1.5, "y": -1.5, "yaw": 0.0},
    "goal": {"x": 1.5, "y": 1.5},
    "obstacles": [
        {"kind": "box", "x": 0.0, "y": 0.0, "width": 0.4, "height": 0.2, "yaw": 0.0},
        {"kind": "segment", "x1": -1.0, "y1": 1.0, "x2": 0.0, "y2": 1.0, "thickness": 0.05},
        {"kind": "circle", "x": 1.7, "y": -1.0, "radius": 0.2},
        {"kind": "circle", "x": -1.0, "y": 0.5, "radius": 0.2, "velocity": [0.1, 0.0]},
    ],
}


@pytest.fixture
def fields_app(app: LabApp) -> LabApp:
    app.doc.load(World.from_dict(WORLD))
    return app


def test_x_y_yaw_fields_move_and_turn_the_selection(fields_app, notes) -> None:
    app, editor = fields_app, fields_app.editor
    editor.select("obstacle:0")
    f = editor.fields
    assert f.pose_inputs["x"].visible and f.pose_inputs["yaw"].visible
    assert not f.length_input.visible and f.size_inputs["width"].visible
    f.pose_inputs["x"].value = 0.5
    f.pose_inputs["y"].value = -0.25
    f.pose_inputs["yaw"].value = 90.0
    box = app.doc.data["obstacles"][0]
    assert (box["x"], box["y"], box["yaw"]) == pytest.approx((0.5, -0.25, math.pi / 2))
    assert app.player.env.world.obstacles[0].x == pytest.approx(0.5)  # playback sees it
    assert editor.gizmo is not None and editor.gizmo.position[0] == pytest.approx(0.5)

    before = app.doc.data
    f.pose_inputs["x"].value = 2.5  # past the wall at x = 2
    assert notes[-1][1] == "X (m): must be in -2.000..2.000 (inside), got 2.5"
    assert app.doc.data == before and f.pose_inputs["x"].value == 0.5

    editor.select("start")  # the start keeps the robot (burger, 0.105 m) inside
    assert f.pose_inputs["yaw"].visible and not f.size_inputs["radius"].visible
    f.pose_inputs["yaw"].value = -45.0
    assert app.doc.data["start"]["yaw"] == pytest.approx(-math.pi / 4)
    f.pose_inputs["y"].value = -1.95
    assert "Y (m): must be in -1.895..1.895 (the robot inside the walls)" in notes[-1][1]
    editor.select("goal")
    assert not f.pose_inputs["yaw"].visible  # a goal has no heading
    f.pose_inputs["x"].value = 1.2
    assert app.doc.data["goal"] == {"x": 1.2, "y": 1.5}
    editor.select("obstacle:3")  # moving: its whole extent stays inside
    f.pose_inputs["x"].value = 1.9
    assert "X (m): must be in -1.800..1.800" in notes[-1][1]
    assert app.doc.undo() and app.doc.data["goal"]["x"] == 1.5  # each field edit: one undo


def test_a_wall_has_a_length_and_nothing_grows_through_the_outer_wall(fields_app, notes) -> None:
    app, editor = fields_app, fields_app.editor
    f = editor.fields
    editor.select("obstacle:1")
    assert f.length_input.visible and f.length_input.value == pytest.approx(1.0)
    assert f.pose_inputs["yaw"].visible
    f.length_input.value = 1.6  # about its midpoint (-0.5, 1)
    wall = app.doc.data["obstacles"][1]
    assert (wall["x1"], wall["x2"], wall["y1"], wall["y2"]) == pytest.approx((-1.3, 0.3, 1, 1))
    f.length_input.value = 5.0  # would poke through both side walls
    assert notes[-1][1].startswith("obstacles[1].length: 5 would reach through the outer wall")
    assert "at most 3.000 here" in notes[-1][1]  # both ends at the walls: 2 × (2 − 0.5)
    f.length_input.value = -1.0
    assert notes[-1][1] == "obstacles[1].length: must be > 0, got -1"
    assert app.doc.data["obstacles"][1] == wall

    editor.select("obstacle:2")  # a fixed circle 0.1 m from the right wall
    radius = f.size_inputs["radius"]
    radius.value = 0.5
    assert "obstacles[2].radius: 0.5 would reach through the outer wall" in notes[-1][1]
    assert "at most 0.300 here" in notes[-1][1] and radius.value == 0.2
    radius.value = 0.3  # up to the wall is fine
    radius.value = 0.1  # shrinking always is
    assert app.doc.data["obstacles"][2]["radius"] == pytest.approx(0.1)


def test_an_armed_add_is_cancelled_by_the_button_and_a_click_on_an_obstacle_selects_it(
    fields_app, notes
) -> None:
    app, editor = fields_app, fields_app.editor
    n = len(app.doc.data["obstacles"])
    editor.add_buttons.value = "Add circle"
    assert editor.armed == "circle" and editor.cancel_add_button.visible
    editor.cancel_add()  # what "Cancel add" (and Esc, in the page) runs
    assert editor.armed is None and not editor.cancel_add_button.visible
    floor_click(app, 1.0, -1.0)
    assert len(app.doc.data["obstacles"]) == n  # disarmed: nothing placed

    editor.add_buttons.value = "Add box"
    floor_click(app, 0.05, 0.02)  # on the box at the origin
    assert len(app.doc.data["obstacles"]) == n and editor.selected == "obstacle:0"
    assert editor.armed is None
    editor.add_buttons.value = "Add box"
    editor.pick("obstacle:1")  # the obstacle's own click handler, also while armed
    assert editor.selected == "obstacle:1" and editor.armed is None


def test_a_click_ray_hits_the_obstacle_it_enters_from_above() -> None:
    data = WORLD
    down = np.array([0.0, 0.0, -1.0])
    assert obstacle_hit(data, np.array([0.1, 0.05, 3.0]), down) == 0
    assert obstacle_hit(data, np.array([0.3, 0.3, 3.0]), down) is None
    slanted = np.array([0.0, 1.0, -1.0]) / math.sqrt(2)  # hits the box's side near its top
    assert obstacle_hit(data, np.array([0.0, -0.3, 0.3]), slanted) == 0
