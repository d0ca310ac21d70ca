"""The 3D scene the app draws, read from the viser scene nodes a page is sent: walls, floor,
obstacles, robot, start and goal, LiDAR rays, the trail and the outcome label."""

from __future__ import annotations

import numpy as np
import pytest

from lab.ui.app import LabApp
from lab.ui.scene import WALL_THICKNESS, ray_colors
from lab.ui.shapes import yaw_quaternion
from lab.ui.trail import CHUNK, MAX_POINTS, TRAIL_NEW, TRAIL_OLD, Trail
from tests.ui.helpers import Seeker, node


def xy_extent(mesh) -> np.ndarray:
    """Width and depth (m) of a mesh node's vertices on the floor plane."""
    v = np.asarray(mesh.vertices)[:, :2]
    return v.max(axis=0) - v.min(axis=0)


def test_the_arena_floor_and_every_obstacle_are_drawn(app: LabApp) -> None:
    data = app.doc.data
    width, height = data["arena"]["width"], data["arena"]["height"]
    floor = node(app, "/world/floor")
    assert (floor.width, floor.height) == pytest.approx(
        (width + 2 * WALL_THICKNESS, height + 2 * WALL_THICKNESS)
    )
    walls = [node(app, f"/world/walls/{k}") for k in range(4)]
    xs = sorted(abs(w.position[0]) for w in walls)
    ys = sorted(abs(w.position[1]) for w in walls)
    assert xs[-1] == pytest.approx((width + WALL_THICKNESS) / 2)  # east and west, just outside
    assert ys[-1] == pytest.approx((height + WALL_THICKNESS) / 2)  # north and south
    obstacles = data["obstacles"]
    assert len(obstacles) >= 2
    for i, ob in enumerate(obstacles):
        mesh = node(app, f"/world/obstacles/{i}")
        assert tuple(mesh.position[:2]) == pytest.approx((ob["x"], ob["y"]))
        if ob["kind"] == "circle":
            assert xy_extent(mesh) == pytest.approx([2 * ob["radius"]] * 2, rel=0.01)
        if ob["kind"] == "box":
            assert xy_extent(mesh) == pytest.approx([ob["width"], ob["height"]])
            assert np.allclose(mesh.wxyz, yaw_quaternion(ob.get("yaw", 0.0)))
    with pytest.raises(KeyError):
        node(app, f"/world/obstacles/{len(obstacles)}")


def test_the_robot_its_heading_start_goal_and_rays_coloured_by_range(app: LabApp) -> None:
    app.player.step_once()
    x, y, yaw = app.player.env.pose
    robot = node(app, "/robot")  # the TurtleBot3-like model (test_robot_model.py), one node
    assert robot.batched_positions.shape == (1, 3)  # its pose a prop, as the rays' points are
    assert tuple(robot.batched_positions[0, :2]) == pytest.approx((x, y), abs=1e-5)
    assert np.allclose(robot.batched_wxyzs[0], yaw_quaternion(yaw), atol=1e-5)

    gx, gy = app.player.env.goal
    goal = node(app, "/world/goal")
    assert goal.visible and tuple(goal.position[:2]) == pytest.approx((gx, gy), abs=1e-5)
    assert node(app, "/world/start").visible  # cluttered samples it: where this episode began

    rays = node(app, "/rays")
    beams = len(app.player.env.unwrapped.beam_angles)
    assert rays.points.shape == (beams, 2, 3)  # one segment per beam, all of them
    lengths = np.linalg.norm(rays.points[:, 1, :2] - rays.points[:, 0, :2], axis=1)
    assert lengths.max() - lengths.min() > 0.5  # near walls and obstacles, and far ones
    assert np.abs(rays.colors.astype(int) - ray_colors(lengths, 0.12, 3.5)).max() <= 1
    near, far = rays.colors[lengths.argmin(), 0], rays.colors[lengths.argmax(), 0]
    assert near[0] > far[0] and near[1] < far[1]  # red when near, green when far

    scan = rays.points.copy()
    app.player.set_policy(Seeker(), "seeker")
    for _ in range(10):
        app.player.step_once()
    assert not np.allclose(node(app, "/rays").points, scan)  # each frame's own scan


def test_the_rays_toggle_hides_and_shows_the_beams(app: LabApp) -> None:
    app.player.step_once()
    app.playback.rays.value = False
    assert not node(app, "/rays").visible
    app.player.step_once()  # a new frame keeps them hidden
    assert not node(app, "/rays").visible
    app.playback.rays.value = True
    assert node(app, "/rays").visible


def test_the_trail_follows_the_episode_fading_and_restarts_with_the_next(app: LabApp) -> None:
    app.player.set_policy(Seeker(), "seeker")
    app.player.reset_episode()
    for _ in range(30):
        app.player.step_once()
    pieces = app.view.trail.handles
    assert pieces and sum(len(p.points) for p in pieces) >= 5
    x, y, _ = app.player.env.pose
    points = np.concatenate([p.points for p in pieces])
    assert tuple(points[-1, 1, :2]) == pytest.approx((x, y), abs=1e-5)  # up to the robot
    assert np.allclose(points[1:, 0], points[:-1, 1])  # one connected path
    assert np.array_equal(pieces[-1].colors[-1, 1], TRAIL_NEW.astype(np.uint8))  # newest
    app.player.reset_episode()
    assert not app.view.trail.handles  # a new episode starts a new trail
    with pytest.raises(KeyError):
        node(app, pieces[0].name)


def test_a_long_trail_resends_only_its_newest_piece_and_fades_by_piece() -> None:
    """Each new point re-sends at most CHUNK segments; older pieces stay, fade, and go."""
    sent: list[tuple[str, int]] = []

    class Handle:
        def __init__(self, name: str, points: np.ndarray, colors: np.ndarray) -> None:
            self.name, self._points, self.colors = name, points, colors
            self.removed = False
            sent.append((name, len(points)))

        @property
        def points(self) -> np.ndarray:
            return self._points

        @points.setter
        def points(self, value: np.ndarray) -> None:
            self._points = value
            sent.append((self.name, len(value)))

        def remove(self) -> None:
            self.removed = True

    class Scene:
        def add_line_segments(self, name: str, points, colors, **_: object) -> Handle:
            return Handle(name, points, colors)

    trail = Trail(Scene())  # type: ignore[arg-type]
    trail.reset((0.0, 0.0))
    for k in range(1, 1000):
        trail.add(0.02 * k, 0.0)
    assert max(n for _, n in sent) <= CHUNK  # never the whole trail at once
    live = [h for h in trail.handles if not h.removed]
    assert live == trail.handles and len(trail.points) <= MAX_POINTS + CHUNK + 1
    assert trail.points[-1] == pytest.approx((0.02 * 999, 0.0))
    firsts = [h.colors[0, 0] for h in live]
    assert np.array_equal(firsts[-1], TRAIL_NEW.astype(np.uint8))
    assert np.array_equal(firsts[0], TRAIL_OLD.astype(np.uint8))  # the oldest piece: faded


def test_an_episode_that_ends_shows_its_outcome_until_the_next_begins(app: LabApp) -> None:
    app.player.set_policy(None, "none", {"max_episode_steps": 5})  # stands still: a timeout
    for _ in range(5):
        app.player.step_once()
    label = node(app, "/world/outcome")
    assert label.text == "TIMEOUT"
    assert tuple(label.position[:2]) == pytest.approx(app.player.env.pose[:2], abs=1e-5)
    app.player.reset_episode()
    with pytest.raises(KeyError):
        node(app, "/world/outcome")
