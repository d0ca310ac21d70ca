"""Obstacle geometry for the lab's scene and editor, on the world JSON format's obstacle dicts.

Everything here works on the plain dicts of the world format (``{"kind": "box", "x": ..., ...}``,
see ``lab.sim.World.to_dict``), so the editor can move an obstacle by building a new dict and the
scene can draw it without knowing lab.sim's classes. Each obstacle has a *pose* — a point on the
floor and a yaw — that the drag gizmo sits on: the centre (and yaw) of a circle or box, the
midpoint (and direction) of a wall segment, the vertex centroid of a polygon (yaw 0). A mesh is
built in that local frame, so moving an obstacle only moves its scene node.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import trimesh

#: Height of the extruded obstacles and walls in the 3D view (metres; the sim is 2-D).
OBSTACLE_HEIGHT = 0.25

Obstacle = dict[str, Any]


def obstacle_pose(ob: Obstacle) -> tuple[float, float, float]:
    """The (x, y, yaw) the gizmo sits on for an obstacle dict."""
    kind = ob["kind"]
    if kind == "circle":
        return float(ob["x"]), float(ob["y"]), 0.0
    if kind == "box":
        return float(ob["x"]), float(ob["y"]), float(ob.get("yaw", 0.0))
    if kind == "segment":
        x1, y1, x2, y2 = (float(ob[k]) for k in ("x1", "y1", "x2", "y2"))
        return (x1 + x2) / 2, (y1 + y2) / 2, math.atan2(y2 - y1, x2 - x1)
    if kind == "polygon":
        pts = np.asarray(ob["points"], dtype=float)
        cx, cy = pts.mean(axis=0)
        return float(cx), float(cy), 0.0
    raise ValueError(f"obstacle kind: must be circle, box, polygon or segment, got {kind!r}")


def _rotate(points: np.ndarray, centre: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    rel = points - centre
    return centre + rel @ np.array([[c, s], [-s, c]])


def moved(ob: Obstacle, dx: float, dy: float, dyaw: float) -> Obstacle:
    """A copy of ``ob`` rotated by ``dyaw`` about its pose point, then translated by (dx, dy)."""
    out = dict(ob)
    kind = ob["kind"]
    if kind == "circle":
        out["x"], out["y"] = ob["x"] + dx, ob["y"] + dy
    elif kind == "box":
        out["x"], out["y"] = ob["x"] + dx, ob["y"] + dy
        out["yaw"] = _wrap(ob.get("yaw", 0.0) + dyaw)
    elif kind == "segment":
        x, y, _ = obstacle_pose(ob)
        ends = np.array([[ob["x1"], ob["y1"]], [ob["x2"], ob["y2"]]], dtype=float)
        ends = _rotate(ends, np.array([x, y]), dyaw) + np.array([dx, dy])
        out["x1"], out["y1"], out["x2"], out["y2"] = (float(v) for v in ends.ravel())
    elif kind == "polygon":
        pts = np.asarray(ob["points"], dtype=float)
        pts = _rotate(pts, pts.mean(axis=0), dyaw) + np.array([dx, dy])
        out["points"] = [[float(px), float(py)] for px, py in pts]
    else:
        obstacle_pose(ob)  # raises the error naming the kind
    return out


def placed(ob: Obstacle, x: float, y: float, yaw: float) -> Obstacle:
    """A copy of ``ob`` whose pose is (x, y, yaw) — how a gizmo drag lands in the world.

    A polygon's pose yaw is always 0, so placing one turns it by ``yaw``: a drag places the
    dict it had when the drag began, never the one the last update made (lab/ui/editor.py).
    """
    x0, y0, yaw0 = obstacle_pose(ob)
    return moved(ob, x - x0, y - y0, yaw - yaw0)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def new_obstacle(kind: str, x: float, y: float) -> Obstacle:
    """A default-sized obstacle of ``kind`` ("circle", "box" or "segment") centred at (x, y)."""
    if kind == "circle":
        return {"kind": "circle", "x": x, "y": y, "radius": 0.15}
    if kind == "box":
        return {"kind": "box", "x": x, "y": y, "width": 0.3, "height": 0.3, "yaw": 0.0}
    if kind == "segment":
        return {
            "kind": "segment",
            "x1": x - 0.4,
            "y1": y,
            "x2": x + 0.4,
            "y2": y,
            "thickness": 0.05,
        }
    raise ValueError(f"new obstacle kind: must be circle, box or segment, got {kind!r}")


def local_mesh(ob: Obstacle, height: float = OBSTACLE_HEIGHT) -> trimesh.Trimesh:
    """The obstacle as a mesh in its pose frame (origin at the pose point, x along its yaw)."""
    kind = ob["kind"]
    if kind == "circle":
        mesh = trimesh.creation.cylinder(radius=float(ob["radius"]), height=height, sections=40)
    elif kind == "box":
        mesh = trimesh.creation.box(extents=(float(ob["width"]), float(ob["height"]), height))
    elif kind == "segment":
        length = math.hypot(ob["x2"] - ob["x1"], ob["y2"] - ob["y1"])
        thickness = float(ob.get("thickness", 0.05))
        mesh = trimesh.creation.box(extents=(max(length, 1e-3), thickness, height))
    elif kind == "polygon":
        pts = np.asarray(ob["points"], dtype=float)
        pts = pts - pts.mean(axis=0)
        return trimesh.creation.extrude_triangulation(pts, triangulate(pts), height)
    else:
        raise ValueError(f"obstacle kind: must be circle, box, polygon or segment, got {kind!r}")
    mesh.apply_translation((0.0, 0.0, height / 2))  # centred primitives: stand them on z = 0
    return mesh


def triangulate(points: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon (either winding); int faces [n - 2, 3].

    Faces come out counter-clockwise, as trimesh's extrusion expects.
    """
    pts = np.asarray(points, dtype=float)
    idx = list(range(len(pts)))
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    if area < 0:
        idx.reverse()
    faces: list[tuple[int, int, int]] = []
    while len(idx) > 3:
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if _cross(pts[a], pts[b], pts[c]) <= 0:
                continue  # reflex corner: not an ear
            others = [i for i in idx if i not in (a, b, c)]
            if any(_inside(pts[i], pts[a], pts[b], pts[c]) for i in others):
                continue
            faces.append((a, b, c))
            idx.pop(k)
            break
        else:  # degenerate (collinear or self-touching) remainder: fan it
            faces.extend((idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1))
            idx = idx[:3]
            break
    faces.append((idx[0], idx[1], idx[2]))
    return np.asarray(faces, dtype=np.int64)


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _inside(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The (w, x, y, z) quaternion of a rotation by ``yaw`` about the vertical axis."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def quaternion_yaw(wxyz: np.ndarray | tuple[float, ...]) -> float:
    """The yaw (rotation about +z) of a (w, x, y, z) quaternion; tilt is discarded."""
    w, x, y, z = (float(v) for v in wxyz)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def floor_point(origin: np.ndarray, direction: np.ndarray) -> tuple[float, float] | None:
    """Where a click ray meets the floor (z = 0), or None when it points away from it."""
    if direction[2] >= -1e-9:
        return None
    t = -origin[2] / direction[2]
    hit = origin + t * direction
    return float(hit[0]), float(hit[1])
