"""Where an episode starts and ends: explicit poses checked, missing ones sampled.

Sampling draws uniformly over the arena from the env's own RNG and keeps the first candidate
whose footprint clears every obstacle (moving ones at their reset positions) and wall by
``CLEARANCE`` metres; the goal must also lie ``min_distance`` from the start. With a planner,
pairs with no collision-free path between them are redrawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from lab.sim.batch_arrays import Shapes
from lab.sim.geometry import Geometry, compile_world
from lab.sim.kernels import clearance_points, first_free
from lab.sim.shapes import Point, Pose, WorldError
from lab.sim.world import World

CLEARANCE = 0.1
_BATCH = 32
_TRIES = 50


def clearance(geom: Geometry, points: np.ndarray) -> np.ndarray:
    """Compiled twin of ``geometry.clearance_np``: clearance at each point [K, 2]."""
    out = np.empty(len(points))
    clearance_points(np.ascontiguousarray(points, dtype=np.float64), Shapes.of(geom), out)
    return out


def min_goal_distance(world: World) -> float:
    """1 m, or less in arenas too small for that."""
    return min(1.0, 0.4 * min(world.arena.width, world.arena.height))


def _sample_point(
    geom: Geometry,
    rng: np.random.Generator,
    radius: float,
    near: tuple[float, float] | None,
    min_distance: float,
) -> tuple[float, float]:
    hw, hh = geom.half
    mx, my = hw - radius - CLEARANCE, hh - radius - CLEARANCE
    if mx <= 0 or my <= 0:
        raise WorldError(f"arena: too small for a robot of radius {radius:g} m")
    nx, ny = near if near is not None else (0.0, 0.0)
    shapes = Shapes.of(geom)
    for _ in range(_TRIES):
        u = rng.random((_BATCH, 2))
        min_d = min_distance if near is not None else 0.0
        k = first_free(u, mx, my, shapes, radius + CLEARANCE, nx, ny, min_d)
        if k >= 0:
            return float((2.0 * u[k, 0] - 1.0) * mx), float((2.0 * u[k, 1] - 1.0) * my)
    raise WorldError(
        f"world: found no free place for a robot of radius {radius:g} m "
        f"(with {CLEARANCE:g} m clearance) after {_TRIES * _BATCH} tries"
    )


def check_placement(geom: Geometry, x: float, y: float, radius: float, field: str) -> None:
    """Raise a WorldError naming ``field`` if a robot at (x, y) would be in collision."""
    clear = float(clearance(geom, np.array([[x, y]]))[0])
    if clear <= radius:
        raise WorldError(
            f"{field}: ({x:g}, {y:g}) puts the robot (radius {radius:g} m) in "
            f"collision (clearance {clear:.3f} m)"
        )


def free_points(world: World, points: np.ndarray, radius: float) -> np.ndarray:
    """bool [K]: where a robot of ``radius`` may stand at each point [K, 2] of ``world`` (inside
    the arena, touching no obstacle — moving ones where they start — nor wall): exactly the
    places ``reset`` accepts as a given start or goal, tested in one compiled call."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    inside = (np.abs(pts[:, 0]) <= world.arena.width / 2) & (
        np.abs(pts[:, 1]) <= world.arena.height / 2
    )
    return inside & (clearance(compile_world(world), pts) > radius)


def _given(value: Any, cls: type[Pose] | type[Point], field: str) -> Any:
    """An explicit start/goal from options: an instance, a dict, or None."""
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, Pose | Point):  # a Pose given as goal, or vice versa
        return cls(value.x, value.y)
    return cls.from_dict(value, field)


def choose_start_goal(
    world: World,
    geom: Geometry,
    rng: np.random.Generator,
    radius: float,
    options: Mapping[str, Any],
    planner: Callable[[Pose, Point], float] | None,
) -> tuple[Pose, Point, float]:
    """Start, goal and shortest path length (nan without a planner) for a new episode.

    ``options["start"]``/``["goal"]`` override the world's; either may still be sampled."""
    start = _given(options.get("start"), Pose, "options.start") or world.start
    goal = _given(options.get("goal"), Point, "options.goal") or world.goal
    for name, p in (("start", start), ("goal", goal)):
        if p is not None:
            if not world.arena.contains(p.x, p.y):
                raise WorldError(f"{name}: ({p.x:g}, {p.y:g}) is outside the arena")
            check_placement(geom, p.x, p.y, radius, name)
    for _ in range(_TRIES):
        s = start
        if s is None:
            xy = _sample_point(geom, rng, radius, None, 0.0)
            s = Pose(xy[0], xy[1], float(rng.uniform(-math.pi, math.pi)))
        g = goal or Point(*_sample_point(geom, rng, radius, (s.x, s.y), min_goal_distance(world)))
        length = planner(s, g) if planner is not None else math.nan
        if math.isfinite(length) or planner is None or (start is not None and goal is not None):
            return s, g, length
    raise WorldError("world: found no start/goal pair joined by a collision-free path")
