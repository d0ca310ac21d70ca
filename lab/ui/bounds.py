"""Where in the arena the editor may put things: clamping dragged items inside the walls.

The arena is the walled rectangle centred on the origin, ``width`` × ``height`` (the world
dict's ``arena``). A drag that runs past a wall stops at the wall instead of carrying the item
out of the world:

- the **start** and the **goal** keep the whole robot inside: their centre stays the robot's
  radius from each wall (`clamp_robot`), since lab.sim starts no episode with either closer
  (the robot has to stand at the goal, too). The editor passes the radius of the robot that
  drives now (the playback's, which a loaded checkpoint's config chooses), so they can go
  exactly as close to a wall as that robot fits; where no robot is known the margin is
  `LARGEST_ROBOT_RADIUS`, since a place that fits the largest preset fits them all. (Room
  from the obstacles is not clamped: the world refuses such an edit, lab/ui/world_doc.py);
- a **fixed obstacle** keeps its pose point (centre, wall midpoint, polygon centroid), where
  the gizmo sits, inside: a shape that pokes through a wall is still a valid world (nothing
  drives outside), and clamping only that point lets an obstacle be pushed right up to a wall;
- a **moving obstacle** keeps its whole extent inside, which ``lab.sim.World`` requires of
  them (they bounce off the walls from where they start).

Everything works on the world format's plain dicts, like lab/ui/shapes.py.
"""

from __future__ import annotations

from typing import Any

from lab.sim import ROBOTS, extent, obstacle_from_dict
from lab.ui.shapes import placed

#: The largest robot preset's radius (m): the start's margin from the walls when no robot is known.
LARGEST_ROBOT_RADIUS = max(spec.radius for spec in ROBOTS.values())
#: Clamped positions sit this far inside their bound, so rounding never lands them outside.
EPS = 1e-6


def half_sizes(arena: dict[str, Any]) -> tuple[float, float]:
    """Half the arena's width and height: the walls are at |x| = hw and |y| = hh."""
    return float(arena["width"]) / 2, float(arena["height"]) / 2


def inside(arena: dict[str, Any], x: float, y: float) -> bool:
    """Whether (x, y) is inside the walls (on a wall counts as inside, as in lab.sim)."""
    hw, hh = half_sizes(arena)
    return abs(x) <= hw and abs(y) <= hh


def clamp_point(
    arena: dict[str, Any], x: float, y: float, margin: float = 0.0
) -> tuple[float, float]:
    """(x, y) moved to the nearest point at least ``margin`` inside the walls (the centre
    when the arena is narrower than two margins)."""
    hw, hh = half_sizes(arena)
    return _clamp(x, -hw + margin, hw - margin), _clamp(y, -hh + margin, hh - margin)


def clamp_robot(
    arena: dict[str, Any], x: float, y: float, robot_radius: float | None = None
) -> tuple[float, float]:
    """The start or goal position nearest (x, y) where a robot of ``robot_radius`` is wholly
    inside the walls (no robot known, None: the largest preset's radius)."""
    margin = LARGEST_ROBOT_RADIUS if robot_radius is None else robot_radius
    return clamp_point(arena, x, y, margin=margin)


def clamp_obstacle(
    arena: dict[str, Any], ob: dict[str, Any], x: float, y: float, yaw: float
) -> tuple[float, float]:
    """The pose point nearest (x, y) allowed for obstacle ``ob`` posed there at ``yaw``: its
    pose point inside the walls, or its whole extent for a moving obstacle (module docstring)."""
    if ob.get("velocity") is None:
        return clamp_point(arena, x, y)
    x0, y0, x1, y1 = extent(obstacle_from_dict(placed(ob, x, y, yaw), "obstacle"))
    hw, hh = half_sizes(arena)
    # Offsets of the extent from the pose point do not change when the obstacle translates.
    return (
        _clamp(x, -hw + (x - x0), hw - (x1 - x)),
        _clamp(y, -hh + (y - y0), hh - (y1 - y)),
    )


def _clamp(value: float, low: float, high: float) -> float:
    low, high = low + EPS, high - EPS
    if low > high:  # the item is wider than the room it has: centre it
        return (low + high) / 2
    return min(max(value, low), high)
