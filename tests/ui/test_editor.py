"""The world editor's handlers, driven without a browser: drags, adds, sizes, presets, files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lab.sim import World
from lab.ui.app import LabApp
from lab.ui.editor import CUSTOM
from lab.ui.shapes import obstacle_pose
from tests.ui.helpers import make_server, node
from tests.ui.wire import WireClient


def obstacle(app: LabApp, i: int) -> dict:
    return app.player.env.world.obstacles[i].to_dict()


def test_dragging_an_obstacle_moves_it_in_the_playing_env_and_undoes_in_one_step(
    app: LabApp,
) -> None:
    before = obstacle(app, 0)
    robot = app.player.env.pose
    app.editor.select("obstacle:0")
    app.editor.begin_drag()
    for k in range(1, 6):  # a drag is many small updates
        app.editor.drag_to(before["x"] + 0.1 * k, before["y"] - 0.05 * k, 0.2)
    app.editor.end_drag()
    after = obstacle(app, 0)
    assert (after["x"], after["y"], after["yaw"]) == pytest.approx(
        (before["x"] + 0.5, before["y"] - 0.25, 0.2)
    )
    assert app.player.env.pose == robot  # the robot stays where it was
    app.editor.undo_button.value = True
    assert obstacle(app, 0) == before  # the whole drag is one undo step
    assert not app.doc.can_undo


def test_add_resize_delete_and_a_bad_size_changes_nothing(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    n = len(app.doc.data["obstacles"])
    key = app.editor.add_at("circle", -1.2, -1.4)
    assert key == f"obstacle:{n}" and app.editor.selected == key
    assert len(app.player.env.world.obstacles) == n + 1
    radius = app.editor.size_inputs["radius"]
    assert radius.visible and not app.editor.size_inputs["width"].visible
    radius.value = 0.25
    assert app.doc.data["obstacles"][n]["radius"] == 0.25
    radius.value = -1.0
    assert app.doc.data["obstacles"][n]["radius"] == 0.25  # unchanged
    assert radius.value == 0.25  # the field shows the value still in force
    assert notes and "radius" in notes[-1][1] and "-1" in notes[-1][1]
    app.editor.delete_button.value = True
    assert len(app.doc.data["obstacles"]) == n and app.editor.selected is None


def test_moving_the_goal_while_driving_sends_the_robot_to_the_new_goal(app: LabApp) -> None:
    app.editor.random_start_goal.value = False  # cluttered samples them: fix a pair
    assert app.doc.data["goal"] == {"x": 1.0, "y": 1.0}
    app.editor.select("goal")
    app.editor.drag_to(-1.2, 1.4, 0.0)
    frames = []
    app.player._render = frames.append
    app.player.step_once()
    assert frames[-1].goal == pytest.approx({"x": -1.2, "y": 1.4}, abs=1e-4)


def test_presets_random_start_goal_and_files(
    app: LabApp, tmp_path: Path, notes: list[tuple[str, str]]
) -> None:
    app.editor.preset.value = "escape"
    assert app.player.env.world.name == "escape"
    app.editor.random_start_goal.value = False
    fixed = app.doc.data["start"]
    app.editor.random_start_goal.value = True
    assert app.doc.data["start"] is None and app.doc.data["goal"] is None
    app.editor.random_start_goal.value = False
    assert app.doc.data["start"] == fixed

    path = tmp_path / "worlds" / "w.json"  # the worlds folder next to the runs folder
    app.editor.file.value = "w"
    app.editor.save_button.value = True
    assert json.loads(path.read_text())["name"] == "w"
    app.editor.preset.value = "empty"
    app.editor.load_button.value = True
    assert app.player.env.world.name == "w" and app.doc.data["obstacles"]

    app.editor.file.value = "nope.json"
    app.editor.load_button.value = True
    assert "no world nope.json" in notes[-1][1] and app.player.env.world.name == "w"


def test_the_preset_dropdown_names_the_world_on_screen(tmp_path: Path) -> None:
    """The preset the lab opened on; "custom" for a world from a file or an edited one, and
    choosing a preset again brings it back."""
    server = make_server()
    app = LabApp(server, World.preset("empty"), runs_dir=tmp_path, shipped_policy=tmp_path / "x")
    try:
        preset = app.editor.preset
        assert preset.value == "empty" and tuple(preset.options) == tuple(World.presets())
        app.editor.add_at("circle", 0.5, 0.5)
        assert preset.value == CUSTOM and CUSTOM in preset.options
        preset.value = "empty"
        assert app.doc.data == World.preset("empty").to_dict() and CUSTOM not in preset.options
        app.editor.undo_button.value = True  # back to the edited world
        assert preset.value == CUSTOM
    finally:
        app.close()
        server.stop()
    edited = {**World.preset("escape").to_dict(), "name": "my escape"}
    server = make_server()
    app = LabApp(server, World.from_dict(edited), runs_dir=tmp_path, shipped_policy=tmp_path / "x")
    try:
        assert app.editor.preset.value == CUSTOM
    finally:
        app.close()
        server.stop()


def test_choosing_random_then_cluttered_from_the_preset_dropdown(app: LabApp) -> None:
    app.editor.preset.value = "random"
    world = app.player.env.world
    assert world.name == "random" and world.procedural  # a fresh layout every episode
    assert app.doc.data == World.preset("random").to_dict()
    app.editor.preset.value = "cluttered"
    world = app.player.env.world
    assert world.name == "cluttered" and not world.procedural
    n = len(world.obstacles)
    assert [node(app, f"/world/obstacles/{i}") for i in range(n)]  # drawn, and no more
    with pytest.raises(KeyError):
        node(app, f"/world/obstacles/{n}")


def add_through_page(app: LabApp, page: WireClient, button: str, x: float, y: float) -> dict:
    """Press ``button`` ("Add box"...) and click the floor at (x, y), as a page does; returns
    the obstacle that appeared."""
    n = len(app.doc.data["obstacles"])
    page.set("Add at click", button)
    page.wait_for(lambda: app.editor.armed is not None, 10, f"{button} to arm")
    page.click_floor(x, y)
    page.wait_for(lambda: len(app.doc.data["obstacles"]) == n + 1, 10, f"{button} to add")
    assert app.editor.armed is None  # one click, one obstacle
    assert app.editor.selected == f"obstacle:{n}"
    assert tuple(node(app, f"/world/obstacles/{n}").position[:2]) == pytest.approx((x, y))
    return app.player.env.world.obstacles[n].to_dict()  # in the playing env


def test_add_a_box_and_a_wall_where_the_page_clicks_the_floor(app: LabApp) -> None:
    with WireClient(f"http://127.0.0.1:{app.server.get_port()}") as page:
        page.pump(1.0)
        box = add_through_page(app, page, "Add box", -1.3, -1.5)
        assert box["kind"] == "box" and (box["x"], box["y"]) == pytest.approx((-1.3, -1.5))
        wall = add_through_page(app, page, "Add wall", 1.2, -1.6)
        assert wall["kind"] == "segment" and obstacle_pose(wall)[:2] == pytest.approx((1.2, -1.6))
