"""A world compiled to flat arrays, and the numpy clearance the planner and episode sampling use.

Every obstacle becomes primitives the kernels understand: circles (x, y, r), oriented boxes
(cx, cy, cos yaw, sin yaw, half-width, half-height) and segments (x1, y1, x2, y2), the last
tagged with the polygon they bound (−1 for a bare wall). Moving obstacles are "bodies": each
primitive row names its body, and a body carries its centre, velocity, bounding radius and
half extents. ``clearance_np`` is the vectorised signed distance for many points at once
(start/goal sampling, the shortest-path planner); the envs' per-step geometry is the compiled
kernels' (``kernels.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lab.sim.shapes import Box, Circle, Polygon, Segment, extent
from lab.sim.world import World

BODY_COLS = 7  # x, y, vx, vy, bounding radius, half extent x, half extent y


@dataclass
class Geometry:
    """One world as arrays (float64 unless noted)."""

    circles: np.ndarray  # [C, 3]
    boxes: np.ndarray  # [O, 6]
    segs: np.ndarray  # [S, 4]
    seg_poly: np.ndarray  # int64 [S], polygon id or -1
    circ_body: np.ndarray  # int64 [C], body id or -1
    box_body: np.ndarray  # int64 [O]
    seg_body: np.ndarray  # int64 [S]
    bodies: np.ndarray  # [M, BODY_COLS]
    half: tuple[float, float]  # arena half width, half height


def compile_world(world: World, static_only: bool = False) -> Geometry:
    """Flatten a world's obstacles into primitive arrays (``static_only`` drops movers)."""
    circles, boxes, segs, seg_poly = [], [], [], []
    circ_body, box_body, seg_body, bodies = [], [], [], []
    n_poly = 0
    for ob in world.obstacles:
        if static_only and ob.velocity is not None:
            continue
        body = -1
        if ob.velocity is not None:
            body = len(bodies)
            bodies.append(body_row(ob))
        if isinstance(ob, Segment) and ob.thickness > 0:
            ob = ob.as_box()
        if isinstance(ob, Circle):
            circles.append((ob.x, ob.y, ob.radius))
            circ_body.append(body)
        elif isinstance(ob, Box):
            boxes.append(
                (ob.x, ob.y, math.cos(ob.yaw), math.sin(ob.yaw), ob.width / 2, ob.height / 2)
            )
            box_body.append(body)
        elif isinstance(ob, Segment):
            segs.append((ob.x1, ob.y1, ob.x2, ob.y2))
            seg_poly.append(-1)
            seg_body.append(body)
        elif isinstance(ob, Polygon):
            pts = ob.points
            for i in range(len(pts)):
                a, b = pts[i], pts[(i + 1) % len(pts)]
                segs.append((a[0], a[1], b[0], b[1]))
                seg_poly.append(n_poly)
                seg_body.append(body)
            n_poly += 1

    def arr(rows: list, cols: int) -> np.ndarray:
        return np.array(rows, dtype=np.float64).reshape(len(rows), cols)

    def ids(rows: list) -> np.ndarray:
        return np.array(rows, dtype=np.int64)

    return Geometry(
        arr(circles, 3),
        arr(boxes, 6),
        arr(segs, 4),
        ids(seg_poly),
        ids(circ_body),
        ids(box_body),
        ids(seg_body),
        arr(bodies, BODY_COLS),
        (world.arena.width / 2, world.arena.height / 2),
    )


def body_centre(ob: Circle | Box | Polygon | Segment) -> tuple[float, float]:
    """The point a moving obstacle's body tracks: its centre, for a polygon the middle of its
    bounding box (not the vertex mean), so that its half extents about it are exact and a
    wall bounce happens where the polygon touches the wall."""
    if isinstance(ob, Polygon):
        x0, y0, x1, y1 = extent(ob)
        return (x0 + x1) / 2, (y0 + y1) / 2
    return ob.centre


def body_row(ob: Circle | Box | Polygon | Segment) -> tuple[float, ...]:
    """A moving obstacle's ``bodies`` row: centre (``body_centre``), velocity, bounding radius
    and the exact half extents of its vertices about that centre."""
    cx, cy = body_centre(ob)
    if isinstance(ob, Circle):
        rb, ex, ey = ob.radius, ob.radius, ob.radius
    else:
        vs = np.array(ob.vertices())
        rb = float(np.max(np.hypot(vs[:, 0] - cx, vs[:, 1] - cy)))
        ex, ey = float(np.max(np.abs(vs[:, 0] - cx))), float(np.max(np.abs(vs[:, 1] - cy)))
    assert ob.velocity is not None
    return (cx, cy, ob.velocity[0], ob.velocity[1], rb, ex, ey)


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners of oriented boxes, [O, 4, 2], counter-clockwise."""
    cx, cy, c, s, hx, hy = (boxes[:, k, None] for k in range(6))
    u = np.array([1.0, -1.0, -1.0, 1.0]) * hx
    v = np.array([1.0, 1.0, -1.0, -1.0]) * hy
    return np.stack([cx + c * u - s * v, cy + s * u + c * v], axis=-1)


def all_segments(geom: Geometry) -> np.ndarray:
    """Every edge of every box and polygon plus bare segments, [E, 4]."""
    corners = box_corners(geom.boxes)
    box_edges = np.concatenate([corners, np.roll(corners, -1, axis=1)], axis=-1).reshape(-1, 4)
    return np.concatenate([box_edges, geom.segs], axis=0)


def point_segment_distance(px: np.ndarray, py: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance from points [K] to segments [E, 4], returned as [K, E]."""
    ax, ay = segs[:, 0], segs[:, 1]
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    wx, wy = px[:, None] - ax, py[:, None] - ay
    ll = np.maximum(ex * ex + ey * ey, 1e-300)
    s = np.clip((wx * ex + wy * ey) / ll, 0.0, 1.0)
    return np.hypot(wx - s * ex, wy - s * ey)


def clearance_np(geom: Geometry, points: np.ndarray, walls: bool = True) -> np.ndarray:
    """Signed distance from each point [K, 2] to the nearest obstacle or wall surface
    (negative inside a solid); a robot of radius R at p collides iff clearance(p) <= R."""
    px, py = points[:, 0].astype(np.float64), points[:, 1].astype(np.float64)
    hw, hh = geom.half
    d = np.minimum(hw - np.abs(px), hh - np.abs(py)) if walls else np.full(len(px), np.inf)
    if len(geom.circles):
        dc = np.hypot(px[:, None] - geom.circles[:, 0], py[:, None] - geom.circles[:, 1])
        d = np.minimum(d, (dc - geom.circles[:, 2]).min(axis=1))
    if len(geom.boxes):
        cx, cy, c, s, hx, hy = (geom.boxes[:, k] for k in range(6))
        rx, ry = px[:, None] - cx, py[:, None] - cy
        lx, ly = np.abs(c * rx + s * ry) - hx, np.abs(-s * rx + c * ry) - hy
        outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
        d = np.minimum(d, (outside + np.minimum(np.maximum(lx, ly), 0.0)).min(axis=1))
    if len(geom.segs):
        ds = point_segment_distance(px, py, geom.segs)
        d = np.minimum(d, ds.min(axis=1))
        for poly in np.unique(geom.seg_poly[geom.seg_poly >= 0]):
            edges = geom.segs[geom.seg_poly == poly]
            inside = _inside_polygon(px, py, edges)
            d = np.where(inside, np.minimum(d, -ds[:, geom.seg_poly == poly].min(axis=1)), d)
    return d


def _inside_polygon(px: np.ndarray, py: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Even-odd rule with a ray towards +x; points [K] against one polygon's edges [E, 4]."""
    x1, y1, x2, y2 = (edges[:, k] for k in range(4))
    crosses = (y1 > py[:, None]) != (y2 > py[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x1 + (py[:, None] - y1) * (x2 - x1) / (y2 - y1)
    return (crosses & (px[:, None] < xint)).sum(axis=1) % 2 == 1
