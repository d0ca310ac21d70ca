"""The editor keeps the world inside its walls: drags stop at the walls, clicks outside add
nothing, and size edits that break the world are refused naming the field.

Drags go through viser's own gizmo message handlers, with the messages a browser sends (drag
start, pose updates, drag end), so the gizmo handle ends up where a browser would see it.
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
import viser
from viser._messages import TransformControlsDragEndMessage as End
from viser._messages import TransformControlsDragStartMessage as Start
from viser._messages import TransformControlsUpdateMessage

import lab.ui.notify
from lab.ui.app import LabApp
from lab.ui.bounds import START_MARGIN
from lab.ui.shapes import yaw_quaternion

HW, HH = 3.7 / 2, 3.85 / 2  # the presets' arena: walls at |x| = HW, |y| = HH


@pytest.fixture
def notes(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    """Every notification the guarded handlers raise, as (title, body)."""
    seen: list[tuple[str, str]] = []
    monkeypatch.setattr(lab.ui.notify, "notify", lambda s, t, b, **k: seen.append((t, b)))
    return seen


def browser_drag(app: LabApp, path: list[tuple[float, float]], yaw: float = 0.0) -> None:
    """Grab the gizmo, move it through ``path`` (floor points) and let go."""
    scene, name, wxyz = app.server.scene, "/gizmo", yaw_quaternion(yaw)

    async def drag() -> None:
        await scene._handle_transform_controls_drag_start(0, Start(name))
        for x, y in path:
            update = TransformControlsUpdateMessage(name, wxyz, (x, y, 0.26))
            await scene._handle_transform_controls_updates(0, update)
        await scene._handle_transform_controls_drag_end(0, End(name))

    asyncio.run(drag())


def floor_click(app: LabApp, x: float, y: float) -> None:
    """A click on the floor at (x, y), seen from straight above, to every scene click handler."""
    event = viser.SceneClickEvent(
        client=None, client_id=0, ray_origin=(x, y, 5.0), ray_direction=(0.0, 0.0, -1.0),
        screen_pos=(0.5, 0.5), modifier=None,
    )  # fmt: skip
    for entry in app.server.scene._scene_pointer_cb:
        if entry.event_type == "click":
            entry.callback(event)


def gizmo_xy(app: LabApp) -> tuple[float, float]:
    assert app.editor.gizmo is not None
    x, y, _ = app.editor.gizmo.position
    return float(x), float(y)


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


def test_the_start_keeps_the_robot_inside_and_the_goal_its_centre(app: LabApp) -> None:
    app.editor.random_start_goal.value = False
    app.editor.select("start")
    browser_drag(app, [(-1.5, 1.5), (-7.0, 8.0)], yaw=0.5)
    start = app.doc.data["start"]
    corner = (-HW + START_MARGIN, HH - START_MARGIN)
    assert (start["x"], start["y"]) == pytest.approx(corner, abs=1e-5)
    assert start["yaw"] == pytest.approx(0.5)
    assert gizmo_xy(app) == pytest.approx(corner, abs=1e-5)

    app.editor.select("goal")
    browser_drag(app, [(0.2, -1.0), (0.3, -30.0)])
    assert app.doc.data["goal"] == pytest.approx({"x": 0.3, "y": -HH}, abs=1e-5)
    assert gizmo_xy(app) == pytest.approx((0.3, -HH), abs=1e-5)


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
