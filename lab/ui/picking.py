"""Which obstacle a click ray hits, from the world dict (no scene query needed).

viser reports a click on the scene as a ray. An obstacle is a prism from the floor up to
`OBSTACLE_HEIGHT`; the ray hits it where a point of the ray between those heights lies inside
its footprint. Sampling the ray at `SAMPLES` heights finds the first obstacle it enters from
above, which is what the user clicked on (its top or its side).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.sim import obstacle_from_dict
from lab.ui.shapes import OBSTACLE_HEIGHT

SAMPLES = 16


def inside_polygon(x: float, y: float, vertices: list[tuple[float, float]]) -> bool:
    """Even-odd rule: whether (x, y) lies inside the polygon ``vertices``."""
    pts = np.asarray(vertices, dtype=float)
    if len(pts) < 3:
        return False
    x0, y0 = pts[:, 0], pts[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return bool(np.count_nonzero(crosses & (x < at)) % 2)


def inside_obstacle(x: float, y: float, ob: dict[str, Any]) -> bool:
    """Whether floor point (x, y) lies inside obstacle dict ``ob``'s footprint."""
    if ob["kind"] == "circle":
        return (x - ob["x"]) ** 2 + (y - ob["y"]) ** 2 <= ob["radius"] ** 2
    return inside_polygon(x, y, obstacle_from_dict(ob, "obstacle").vertices())


def obstacle_hit(world: dict[str, Any], origin: np.ndarray, direction: np.ndarray) -> int | None:
    """The index of the first obstacle the click ray (origin, direction) enters, or None."""
    if direction[2] >= -1e-9:
        return None
    for z in np.linspace(OBSTACLE_HEIGHT, 0.0, SAMPLES):
        x, y, _ = origin + (z - origin[2]) / direction[2] * direction
        for i, ob in enumerate(world["obstacles"]):
            if inside_obstacle(float(x), float(y), ob):
                return i
    return None
