"""Shortest collision-free path length for a disc robot — the l_i of SPL.

A visibility graph over the obstacles inflated by the robot radius: the free space's shortest
path bends only around inflated corners and circles, so its nodes are sampled on small arcs
around every corner and around every circle (at radius ρ/cos(π/K), which keeps each chord
between neighbours at least ρ from the centre, so the graph never cuts a corner). Edges are
straight segments whose distance to every obstacle is at least the robot radius. A* on
this graph overestimates the true length by at most the factor tan(π/K)/(π/K) on the curved
stretches (< 1.3 % for K = 16); straight stretches are exact.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from lab.sim.geometry import Geometry, all_segments, box_corners, clearance_np, compile_world
from lab.sim.jit import kernel
from lab.sim.shapes import Point, Pose
from lab.sim.world import World

ARC_NODES = 16


def shortest_path_length(
    world: World | Geometry,
    start: Pose | Point | tuple[float, float],
    goal: Point | tuple[float, float],
    radius: float,
) -> float:
    """Length (m) of the shortest path from start to goal keeping the robot's footprint
    (a disc of ``radius``) off every static obstacle and wall; ``inf`` if none exists or an
    endpoint is itself in collision. Moving obstacles are ignored (they move out of the way)."""
    geom = compile_world(world, static_only=True) if isinstance(world, World) else world
    s = np.array(start[:2] if isinstance(start, tuple) else (start.x, start.y), dtype=np.float64)
    g = np.array(goal if isinstance(goal, tuple) else (goal.x, goal.y), dtype=np.float64)
    if (clearance_np(geom, np.stack([s, g])) < radius).any():
        return math.inf
    segs = all_segments(geom)
    if _free(geom, segs, s[None], g[None], radius)[0]:
        return float(np.hypot(*(g - s)))
    nodes = np.concatenate([np.stack([s, g]), _arc_nodes(geom, radius)])
    nodes = nodes[np.r_[True, True, clearance_np(geom, nodes[2:]) >= radius]]
    return _astar(geom, segs, nodes, radius)


def _astar(geom: Geometry, segs: np.ndarray, nodes: np.ndarray, radius: float) -> float:
    """A* from node 0 to node 1 with the straight-line heuristic; edges are tested lazily,
    from each expanded node to every node not yet closed."""
    n = len(nodes)
    heuristic = np.hypot(*(nodes - nodes[1]).T)
    cost = np.full(n, math.inf)
    cost[0] = 0.0
    closed = np.zeros(n, dtype=bool)
    heap = [(float(heuristic[0]), 0)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == 1:
            return float(cost[1])
        closed[u] = True
        cand = np.flatnonzero(~closed)
        ok = _free(geom, segs, np.broadcast_to(nodes[u], (len(cand), 2)), nodes[cand], radius)
        cand = cand[ok]
        new = cost[u] + np.hypot(*(nodes[cand] - nodes[u]).T)
        better = new < cost[cand]
        for v, c in zip(cand[better].tolist(), new[better].tolist(), strict=True):
            cost[v] = c
            heapq.heappush(heap, (c + float(heuristic[v]), v))
    return math.inf


def _arc_nodes(geom: Geometry, radius: float) -> np.ndarray:
    """Candidate waypoints around each inflated corner and circle, [N, 2]."""
    eps = 1e-6
    phi = 2.0 * math.pi * np.arange(ARC_NODES) / ARC_NODES
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1) / math.cos(math.pi / ARC_NODES)
    corners = [box_corners(geom.boxes).reshape(-1, 2), geom.segs[:, :2], geom.segs[:, 2:]]
    corners_all = np.concatenate(corners)
    parts = [(corners_all[:, None, :] + (radius + eps) * ring[None]).reshape(-1, 2)]
    if len(geom.circles):
        rho = geom.circles[:, 2:3, None] + radius + eps
        parts.append((geom.circles[:, None, :2] + rho * ring[None]).reshape(-1, 2))
    return np.concatenate(parts) if parts else np.zeros((0, 2))


def _free(
    geom: Geometry, segs: np.ndarray, p: np.ndarray, q: np.ndarray, radius: float
) -> np.ndarray:
    """Whether each straight move p[k] → q[k] keeps the disc clear of everything, [K] bool.
    The walls are convex, so clear endpoints (checked by the caller) suffice for them."""
    out = np.empty(len(p), dtype=np.bool_)
    _free_kernel(
        np.ascontiguousarray(p, dtype=np.float64),
        np.ascontiguousarray(q, dtype=np.float64),
        geom.circles,
        segs,
        radius,
        out,
    )
    return out


@kernel
def _free_kernel(p, q, circles, segs, radius, out):
    for k in range(p.shape[0]):
        out[k] = True
        for j in range(circles.shape[0]):
            if (
                _point_seg(circles[j, 0], circles[j, 1], p[k, 0], p[k, 1], q[k, 0], q[k, 1])
                < circles[j, 2] + radius - 1e-9
            ):
                out[k] = False
                break
        if not out[k]:
            continue
        for j in range(segs.shape[0]):
            if (
                _seg_seg(
                    p[k, 0],
                    p[k, 1],
                    q[k, 0],
                    q[k, 1],
                    segs[j, 0],
                    segs[j, 1],
                    segs[j, 2],
                    segs[j, 3],
                )
                < radius - 1e-9
            ):
                out[k] = False
                break


@kernel
def _point_seg(px, py, ax, ay, bx, by):
    """Distance from point p to segment a→b."""
    ex, ey = bx - ax, by - ay
    t = min(max(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
    return math.hypot(px - ax - t * ex, py - ay - t * ey)


@kernel
def _seg_seg(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance between segments a→b and c→d (0 where they properly cross)."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(
        min(_point_seg(cx, cy, ax, ay, bx, by), _point_seg(dx, dy, ax, ay, bx, by)),
        min(_point_seg(ax, ay, cx, cy, dx, dy), _point_seg(bx, by, cx, cy, dx, dy)),
    )
