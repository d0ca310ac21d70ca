"""Obstacle geometry used by the scene and the editor (pure functions, no viser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.ui.shapes import (
    floor_point,
    local_mesh,
    moved,
    new_obstacle,
    obstacle_pose,
    placed,
    quaternion_yaw,
    triangulate,
    yaw_quaternion,
)

OBSTACLES = [
    {"kind": "circle", "x": 0.5, "y": -0.2, "radius": 0.2},
    {"kind": "box", "x": -0.3, "y": 0.4, "width": 0.4, "height": 0.1, "yaw": 0.7},
    {"kind": "segment", "x1": 0.0, "y1": 0.0, "x2": 1.0, "y2": 1.0, "thickness": 0.05},
    {"kind": "polygon", "points": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.5, 0.3], [0.0, 1.0]]},
]


@pytest.mark.parametrize("ob", OBSTACLES, ids=lambda o: o["kind"])
def test_placed_lands_on_the_asked_pose_and_keeps_the_shape(ob: dict) -> None:
    x0, y0, yaw0 = obstacle_pose(ob)
    out = placed(ob, x0 + 0.3, y0 - 0.2, yaw0 + 0.5)
    x, y, yaw = obstacle_pose(out)
    assert (x, y) == pytest.approx((x0 + 0.3, y0 - 0.2))
    if ob["kind"] in ("box", "segment"):
        assert math.remainder(yaw - yaw0 - 0.5, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    before, after = local_mesh(ob), local_mesh(out)
    assert after.volume == pytest.approx(before.volume, rel=1e-6)


def test_polygon_rotates_about_its_centroid() -> None:
    square = {"kind": "polygon", "points": [[0, 0], [2, 0], [2, 2], [0, 2]]}
    out = moved(square, 0.0, 0.0, math.pi / 2)
    assert sorted(map(tuple, np.round(out["points"], 9))) == [(0, 0), (0, 2), (2, 0), (2, 2)]
    assert obstacle_pose(out)[:2] == pytest.approx((1.0, 1.0))


def test_triangulation_covers_a_concave_polygon_in_either_winding() -> None:
    pts = np.array(OBSTACLES[3]["points"], dtype=float)  # area 1 - 0.35 = 0.65
    for poly in (pts, pts[::-1]):
        faces = triangulate(poly)
        a, b, c = (poly[faces[:, k]] for k in range(3))
        areas = 0.5 * (
            (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        )
        assert len(faces) == len(poly) - 2
        assert np.all(areas > 0)  # counter-clockwise, none inverted
        assert areas.sum() == pytest.approx(0.65)


def test_meshes_are_closed_and_stand_on_the_floor() -> None:
    for ob in OBSTACLES:
        mesh = local_mesh(ob)
        assert mesh.is_watertight, ob["kind"]
        assert mesh.bounds[0][2] == pytest.approx(0.0)


def test_yaw_quaternion_round_trip() -> None:
    for yaw in (-3.0, -0.5, 0.0, 1.2, 3.1):
        assert quaternion_yaw(yaw_quaternion(yaw)) == pytest.approx(yaw)


def test_floor_point_and_unknown_kinds() -> None:
    assert floor_point(np.array([1.0, 2.0, 4.0]), np.array([0.0, 0.5, -1.0])) == (1.0, 4.0)
    assert floor_point(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])) is None
    with pytest.raises(ValueError, match="circle, box or segment"):
        new_obstacle("triangle", 0.0, 0.0)
