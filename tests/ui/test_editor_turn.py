"""Turning with the gizmo's ring: every pose update of a drag poses the item from its shape as
the drag began, so a polygon (which has no yaw of its own) turns by the ring's angle, not by the
sum of the angles the updates reported. Drags go through viser's gizmo message handlers
(tests/ui/helpers.py), start / updates / end as a browser sends them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import World
from lab.ui.app import LabApp
from tests.ui.helpers import gizmo_xy, grab, move, release

HW = 3.7 / 2  # the arena's walls at |x| = HW
TRIANGLE = [[0.2, -0.3], [0.8, -0.3], [0.5, 0.3]]  # vertex centroid (0.5, -0.1): the gizmo's point
WALL = {"kind": "segment", "x1": -1.0, "y1": -1.0, "x2": -0.4, "y2": -1.0, "thickness": 0.05}


def turned(points: list[list[float]], yaw: float, to: tuple[float, float]) -> np.ndarray:
    """``points`` turned by ``yaw`` about their vertex centroid, then moved so it is at ``to``."""
    pts = np.asarray(points, dtype=float)
    c, s = math.cos(yaw), math.sin(yaw)
    rel = pts - pts.mean(axis=0)
    return np.column_stack((c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1])) + to


def load(app: LabApp, *obstacles: dict) -> None:
    arena = {"width": 3.7, "height": 3.85}
    app.doc.load(World.from_dict({"arena": arena, "obstacles": list(obstacles)}))


def points(app: LabApp, i: int = 0) -> np.ndarray:
    """Obstacle ``i``'s vertices in the edited world, checked against the playing env's."""
    pts = np.asarray(app.doc.data["obstacles"][i]["points"])
    np.testing.assert_allclose(pts, app.player.env.world.obstacles[i].points)
    return pts


def test_a_polygon_turns_by_the_rings_angle_and_a_drag_undoes_in_one_step(app: LabApp) -> None:
    load(app, {"kind": "polygon", "points": TRIANGLE})
    app.editor.select("obstacle:0")
    assert gizmo_xy(app) == pytest.approx((0.5, -0.1))
    grab(app)
    for x, y, yaw in [(0.5, -0.1, 0.1), (0.5, -0.1, 0.2), (0.7, 0.0, 0.6), (0.4, 0.3, -0.35)]:
        move(app, x, y, yaw)
        np.testing.assert_allclose(points(app), turned(TRIANGLE, yaw, (x, y)), atol=1e-9)
    release(app)
    after_first = turned(TRIANGLE, -0.35, (0.4, 0.3))
    np.testing.assert_allclose(points(app), after_first, atol=1e-9)
    assert gizmo_xy(app) == pytest.approx((0.4, 0.3))  # the gizmo stays on the centroid

    grab(app)  # the next drag turns from where the last one left the polygon
    for yaw in (0.25, 0.5):
        move(app, 0.4, 0.3, yaw)
    release(app)
    np.testing.assert_allclose(points(app), turned(after_first, 0.5, (0.4, 0.3)), atol=1e-9)

    app.editor.undo_button.value = True  # each drag is one undo step
    np.testing.assert_allclose(points(app), after_first, atol=1e-9)
    app.editor.undo_button.value = True
    np.testing.assert_allclose(points(app), TRIANGLE, atol=1e-12)


def test_a_turning_moving_polygon_keeps_its_turned_shape_inside_the_walls(app: LabApp) -> None:
    load(app, {"kind": "polygon", "points": TRIANGLE, "velocity": [0.1, 0.0]})
    app.editor.select("obstacle:0")
    grab(app)
    for yaw in (0.3, 0.6, 0.9):
        move(app, 5.0, -0.1, yaw)  # pushed past the east wall while turning
    release(app)
    x, _ = gizmo_xy(app)
    np.testing.assert_allclose(points(app), turned(TRIANGLE, 0.9, (x, -0.1)), atol=1e-9)
    assert points(app)[:, 0].max() == pytest.approx(HW, abs=1e-5)  # touching, not through


def test_a_wall_segment_turns_to_the_rings_angle(app: LabApp) -> None:
    load(app, {"kind": "polygon", "points": TRIANGLE}, WALL)
    app.editor.select("obstacle:1")
    assert gizmo_xy(app) == pytest.approx((-0.7, -1.0))
    grab(app)
    for yaw in (0.2, 0.4, math.pi / 2):
        move(app, -0.6, -0.9, yaw)
    release(app)
    wall = app.doc.data["obstacles"][1]
    ends = (wall["x1"], wall["y1"], wall["x2"], wall["y2"])
    assert ends == pytest.approx((-0.6, -1.2, -0.6, -0.6), abs=1e-9)  # 0.6 m long, now along +y
    np.testing.assert_allclose(points(app), TRIANGLE)  # the polygon stayed put
    app.editor.undo_button.value = True
    assert app.doc.data["obstacles"][1] == pytest.approx(WALL)
