"""Geometric primitives of a world: the arena, obstacles, poses — with JSON-dict conversion.

Every shape validates its fields on construction from a dict and raises :class:`WorldError`
naming the offending field (``obstacles[2].radius: must be > 0, got -1``), so a bad world file
fails with a message a user can act on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar


class WorldError(ValueError):
    """A world description is invalid; the message names the field and the allowed range."""


def _number(
    d: Mapping[str, Any],
    key: str,
    where: str,
    *,
    positive: bool = False,
    nonneg: bool = False,
    default: float | None = None,
) -> float:
    """Read a finite float ``d[key]``; raise WorldError naming ``where.key`` if it is bad."""
    field = f"{where}.{key}" if where else key
    if key not in d or d[key] is None:
        if default is not None:
            return default
        raise WorldError(f"{field}: missing (a number is required)")
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WorldError(f"{field}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise WorldError(f"{field}: must be finite, got {value}")
    if positive and value <= 0:
        raise WorldError(f"{field}: must be > 0, got {value:g}")
    if nonneg and value < 0:
        raise WorldError(f"{field}: must be >= 0, got {value:g}")
    return value


def _mapping(value: Any, field: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise WorldError(f"{field}: must be an object, got {type(value).__name__}")
    return value


def _known(d: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> Mapping[str, Any]:
    """``d`` itself, after checking it has no field outside ``allowed`` (a typo such as
    ``velocty`` would otherwise be ignored and silently change the world)."""
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise WorldError(f"{where}.{unknown[0]}: unknown field (allowed: {sorted(allowed)})")
    return d


def _velocity(d: Mapping[str, Any], where: str) -> tuple[float, float] | None:
    """Optional ``velocity: [vx, vy]`` in m/s; a moving obstacle bounces off walls and shapes."""
    v = d.get("velocity")
    if v is None:
        return None
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise WorldError(f"{where}.velocity: must be [vx, vy], got {v!r}")
    return (
        _number({"vx": v[0]}, "vx", f"{where}.velocity"),
        _number({"vy": v[1]}, "vy", f"{where}.velocity"),
    )


def _with_velocity(d: dict[str, Any], velocity: tuple[float, float] | None) -> dict[str, Any]:
    if velocity is not None:
        d["velocity"] = [velocity[0], velocity[1]]
    return d


@dataclass(frozen=True)
class Arena:
    """A walled rectangle centred on the origin; ``width`` along x, ``height`` along y (m)."""

    width: float
    height: float

    @classmethod
    def from_dict(cls, d: Any, where: str = "arena") -> Arena:
        d = _known(_mapping(d, where), ("width", "height"), where)
        return cls(
            _number(d, "width", where, positive=True), _number(d, "height", where, positive=True)
        )

    def to_dict(self) -> dict[str, Any]:
        return {"width": self.width, "height": self.height}

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """True when (x, y) is at least ``margin`` inside the walls."""
        return abs(x) <= self.width / 2 - margin and abs(y) <= self.height / 2 - margin


@dataclass(frozen=True)
class Pose:
    """A robot pose: position (m) and heading ``yaw`` (rad, counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float = 0.0

    @classmethod
    def from_dict(cls, d: Any, where: str = "start") -> Pose:
        d = _known(_mapping(d, where), ("x", "y", "yaw"), where)
        return cls(
            _number(d, "x", where), _number(d, "y", where), _number(d, "yaw", where, default=0.0)
        )

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x, "y": self.y, "yaw": self.yaw}


@dataclass(frozen=True)
class Point:
    """A position in the world frame (m), e.g. the goal."""

    x: float
    y: float

    @classmethod
    def from_dict(cls, d: Any, where: str = "goal") -> Point:
        d = _known(_mapping(d, where), ("x", "y"), where)
        return cls(_number(d, "x", where), _number(d, "y", where))

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x, "y": self.y}


@dataclass(frozen=True)
class Circle:
    """A solid disc of ``radius`` centred at (x, y)."""

    x: float
    y: float
    radius: float
    velocity: tuple[float, float] | None = None
    kind: ClassVar[str] = "circle"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> Circle:
        _known(d, ("kind", "x", "y", "radius", "velocity"), where)
        return cls(
            _number(d, "x", where),
            _number(d, "y", where),
            _number(d, "radius", where, positive=True),
            _velocity(d, where),
        )

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "x": self.x, "y": self.y, "radius": self.radius}
        return _with_velocity(d, self.velocity)

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x, self.y)

    def vertices(self) -> list[tuple[float, float]]:
        """A circle has no corners."""
        return []


@dataclass(frozen=True)
class Box:
    """A solid rectangle: ``width`` along its local x, ``height`` along local y, rotated by yaw."""

    x: float
    y: float
    width: float
    height: float
    yaw: float = 0.0
    velocity: tuple[float, float] | None = None
    kind: ClassVar[str] = "box"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> Box:
        _known(d, ("kind", "x", "y", "width", "height", "yaw", "velocity"), where)
        return cls(
            _number(d, "x", where),
            _number(d, "y", where),
            _number(d, "width", where, positive=True),
            _number(d, "height", where, positive=True),
            _number(d, "yaw", where, default=0.0),
            _velocity(d, where),
        )

    def to_dict(self) -> dict[str, Any]:
        d = {
            "kind": self.kind,
            "x": self.x,
            "y": self.y,
            "width": self.width,
            "height": self.height,
            "yaw": self.yaw,
        }
        return _with_velocity(d, self.velocity)

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x, self.y)

    def vertices(self) -> list[tuple[float, float]]:
        """The four corners, counter-clockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hw, hh = self.width / 2, self.height / 2
        return [
            (self.x + c * u - s * v, self.y + s * u + c * v)
            for u, v in ((hw, hh), (-hw, hh), (-hw, -hh), (hw, -hh))
        ]


@dataclass(frozen=True)
class Polygon:
    """A solid simple polygon given by its vertices (either orientation, at least 3)."""

    points: tuple[tuple[float, float], ...]
    velocity: tuple[float, float] | None = None
    kind: ClassVar[str] = "polygon"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> Polygon:
        _known(d, ("kind", "points", "velocity"), where)
        pts = d.get("points")
        if not isinstance(pts, list | tuple) or len(pts) < 3:
            raise WorldError(f"{where}.points: must be a list of at least 3 [x, y] pairs")
        out = []
        for i, p in enumerate(pts):
            if not isinstance(p, list | tuple) or len(p) != 2:
                raise WorldError(f"{where}.points[{i}]: must be [x, y], got {p!r}")
            out.append(
                (
                    _number({"x": p[0]}, "x", f"{where}.points[{i}]"),
                    _number({"y": p[1]}, "y", f"{where}.points[{i}]"),
                )
            )
        poly = cls(tuple(out), _velocity(d, where))
        if abs(poly.signed_area()) < 1e-9:
            raise WorldError(f"{where}.points: polygon has zero area")
        return poly

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "points": [[x, y] for x, y in self.points]}
        return _with_velocity(d, self.velocity)

    def signed_area(self) -> float:
        """Shoelace area; positive for counter-clockwise vertices."""
        pts = self.points
        return 0.5 * sum(
            pts[i - 1][0] * pts[i][1] - pts[i][0] * pts[i - 1][1] for i in range(len(pts))
        )

    @property
    def centre(self) -> tuple[float, float]:
        n = len(self.points)
        return (sum(p[0] for p in self.points) / n, sum(p[1] for p in self.points) / n)

    def vertices(self) -> list[tuple[float, float]]:
        return list(self.points)


@dataclass(frozen=True)
class Segment:
    """A wall from (x1, y1) to (x2, y2); ``thickness`` > 0 makes it a solid strip (a box)."""

    x1: float
    y1: float
    x2: float
    y2: float
    thickness: float = 0.0
    velocity: tuple[float, float] | None = None
    kind: ClassVar[str] = "segment"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> Segment:
        _known(d, ("kind", "x1", "y1", "x2", "y2", "thickness", "velocity"), where)
        seg = cls(
            _number(d, "x1", where),
            _number(d, "y1", where),
            _number(d, "x2", where),
            _number(d, "y2", where),
            _number(d, "thickness", where, nonneg=True, default=0.0),
            _velocity(d, where),
        )
        if math.hypot(seg.x2 - seg.x1, seg.y2 - seg.y1) < 1e-9:
            raise WorldError(f"{where}: segment has zero length")
        return seg

    def to_dict(self) -> dict[str, Any]:
        d = {
            "kind": self.kind,
            "x1": self.x1,
            "y1": self.y1,
            "x2": self.x2,
            "y2": self.y2,
            "thickness": self.thickness,
        }
        return _with_velocity(d, self.velocity)

    def as_box(self) -> Box:
        """The solid strip a thick segment stands for."""
        length = math.hypot(self.x2 - self.x1, self.y2 - self.y1)
        yaw = math.atan2(self.y2 - self.y1, self.x2 - self.x1)
        return Box(
            (self.x1 + self.x2) / 2,
            (self.y1 + self.y2) / 2,
            length,
            self.thickness,
            yaw,
            self.velocity,
        )

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.x1 + self.x2) / 2, (self.y1 + self.y2) / 2)

    def vertices(self) -> list[tuple[float, float]]:
        if self.thickness > 0:
            return self.as_box().vertices()
        return [(self.x1, self.y1), (self.x2, self.y2)]


Obstacle = Circle | Box | Polygon | Segment
SHAPES: dict[str, type[Obstacle]] = {c.kind: c for c in (Circle, Box, Polygon, Segment)}


def obstacle_from_dict(d: Any, where: str) -> Obstacle:
    """Build the obstacle whose ``kind`` names it; unknown kinds are a WorldError."""
    d = _mapping(d, where)
    kind = d.get("kind")
    if kind not in SHAPES:
        raise WorldError(f"{where}.kind: must be one of {sorted(SHAPES)}, got {kind!r}")
    return SHAPES[kind].from_dict(d, where)


def extent(ob: Obstacle) -> tuple[float, float, float, float]:
    """Axis-aligned bounds (xmin, ymin, xmax, ymax) of an obstacle."""
    if isinstance(ob, Circle):
        return (ob.x - ob.radius, ob.y - ob.radius, ob.x + ob.radius, ob.y + ob.radius)
    vs = ob.vertices()
    xs, ys = [v[0] for v in vs], [v[1] for v in vs]
    return (min(xs), min(ys), max(xs), max(ys))


def translated(
    ob: Obstacle, dx: float, dy: float, velocity: tuple[float, float] | None = None
) -> Obstacle:
    """A copy of ``ob`` moved by (dx, dy), optionally with a new velocity."""
    v = ob.velocity if velocity is None else (float(velocity[0]), float(velocity[1]))
    if isinstance(ob, Circle):
        return Circle(ob.x + dx, ob.y + dy, ob.radius, v)
    if isinstance(ob, Box):
        return Box(ob.x + dx, ob.y + dy, ob.width, ob.height, ob.yaw, v)
    if isinstance(ob, Polygon):
        return Polygon(tuple((x + dx, y + dy) for x, y in ob.points), v)
    return Segment(ob.x1 + dx, ob.y1 + dy, ob.x2 + dx, ob.y2 + dy, ob.thickness, v)
