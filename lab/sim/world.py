"""The World model: arena, obstacles, optional start and goal — one JSON format everywhere.

Format version 1 (presets, files, the UI editor and eval sets all use it)::

    {"version": 1, "name": "cluttered", "procedural": false,
     "arena": {"width": 3.7, "height": 3.85},
     "obstacles": [{"kind": "circle", "x": -0.293, "y": -1.061, "radius": 0.239},
                   {"kind": "box", "x": 0.184, "y": 0.422, "width": 0.081, "height": 0.732,
                    "yaw": 0.604},
                   {"kind": "polygon", "points": [[0, 0], [0.3, 0], [0.1, 0.4]]},
                   {"kind": "segment", "x1": 0, "y1": 0, "x2": 1, "y2": 0, "thickness": 0.05},
                   {"kind": "circle", "x": 0.5, "y": -0.5, "radius": 0.1,
                    "velocity": [0.1, 0.05]}],
     "start": {"x": -1.0, "y": 0.0, "yaw": 0.0},
     "goal": {"x": 1.0, "y": 1.0}}

``start``/``goal`` may be omitted or null: each episode then samples them. ``procedural: true``
(the ``random`` and ``mixed`` presets) asks the env for a fresh seeded layout every episode from
the world's ``generator`` (lab.sim.layouts: ``"scatter"``, the default, or ``"mixed"``, which
draws the arena too); its ``obstacles`` are one example layout.

Limits, checked by validation (a `WorldError` names the limit): each arena side at most
`MAX_ARENA_SIDE` m; at most `MAX_OBSTACLES` obstacles with at most `MAX_VERTICES` vertices in
all (a box 4, a wall 2 — 4 when thick —, a polygon its points, a circle `CIRCLE_VERTICES`);
every obstacle within `MAX_REACH` m of the origin on each axis and overlapping the arena;
speeds at most `MAX_SPEED` m/s; the start and the goal apart. They bound what a world can cost:
the distance field is at most (20 m / 5 cm)² = 160,000 cells, and the shortest-path planner
(lab/sim/planning.py) at most a few thousand nodes — its worst valid world, 22 boxes and a
walled-in goal it must give up on on a 20 m arena, plans in under 1 s and ~120 MB
(tests/sim/test_world_limits.py holds it to its bound). The presets use a fraction of this.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from lab.sim.layouts import GENERATORS
from lab.sim.shapes import (
    Arena,
    Circle,
    Obstacle,
    Point,
    Pose,
    WorldError,
    extent,
    obstacle_from_dict,
)

FORMAT_VERSION = 1
MAX_ARENA_SIDE = 20.0  # m, the arena's width and height
MAX_OBSTACLES = 50
MAX_VERTICES = 96  # all obstacles together
CIRCLE_VERTICES = 4  # what a circle counts towards MAX_VERTICES (the planner rings it)
MAX_REACH = 20.0  # m: every obstacle within |x|, |y| <= MAX_REACH
MAX_SPEED = 5.0  # m/s, a moving obstacle's speed
_PRESETS = ("empty", "cluttered", "escape", "random", "moving", "mixed")
_ALLOWED_KEYS = {
    "version",
    "name",
    "arena",
    "obstacles",
    "start",
    "goal",
    "procedural",
    "generator",
}


@dataclass
class World:
    """A navigation world: a walled arena centred on the origin and the obstacles inside it."""

    arena: Arena
    obstacles: list[Obstacle] = field(default_factory=list)
    start: Pose | None = None
    goal: Point | None = None
    name: str = "world"
    procedural: bool = False
    generator: str = "scatter"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check what a shape cannot check alone: the limits (module docstring), start, goal and
        movers inside the arena, every obstacle overlapping it, start and goal apart."""
        if self.generator not in GENERATORS:
            raise WorldError(
                f"generator: unknown generator {self.generator!r} (generators: "
                f"{', '.join(GENERATORS)})"
            )
        self._check_limits()
        if self.start is not None and not self.arena.contains(self.start.x, self.start.y):
            raise WorldError(
                f"start: ({self.start.x:g}, {self.start.y:g}) is outside the arena "
                f"(|x| <= {self.arena.width / 2:g}, |y| <= {self.arena.height / 2:g})"
            )
        if self.goal is not None and not self.arena.contains(self.goal.x, self.goal.y):
            raise WorldError(
                f"goal: ({self.goal.x:g}, {self.goal.y:g}) is outside the arena "
                f"(|x| <= {self.arena.width / 2:g}, |y| <= {self.arena.height / 2:g})"
            )
        if (
            self.start is not None
            and self.goal is not None
            and math.hypot(self.goal.x - self.start.x, self.goal.y - self.start.y) < 1e-6
        ):
            raise WorldError(
                f"goal: must differ from the start (both at ({self.goal.x:g}, {self.goal.y:g}))"
            )
        hw, hh = self.arena.width / 2, self.arena.height / 2
        for i, ob in enumerate(self.obstacles):
            x0, y0, x1, y1 = extent(ob)
            if x0 >= hw or x1 <= -hw or y0 >= hh or y1 <= -hh:
                raise WorldError(
                    f"obstacles[{i}]: lies entirely outside the arena "
                    f"(|x| <= {hw:g}, |y| <= {hh:g})"
                )
            if ob.velocity is None:
                continue
            if x0 < -hw or x1 > hw or y0 < -hh or y1 > hh:
                raise WorldError(
                    f"obstacles[{i}]: a moving obstacle must start fully inside "
                    f"the arena (|x| <= {hw:g}, |y| <= {hh:g})"
                )

    def _check_limits(self) -> None:
        for key in ("width", "height"):
            side = getattr(self.arena, key)
            if side > MAX_ARENA_SIDE:
                raise WorldError(f"arena.{key}: must be <= {MAX_ARENA_SIDE:g} m, got {side:g}")
        _check_count(len(self.obstacles))
        total = 0
        for i, ob in enumerate(self.obstacles):
            total += CIRCLE_VERTICES if isinstance(ob, Circle) else len(ob.vertices())
            x0, y0, x1, y1 = extent(ob)
            if min(x0, y0) < -MAX_REACH or max(x1, y1) > MAX_REACH:
                raise WorldError(
                    f"obstacles[{i}]: must lie within |x|, |y| <= {MAX_REACH:g} m "
                    f"(reaches {max(-x0, -y0, x1, y1):g})"
                )
            if ob.velocity is not None and math.hypot(*ob.velocity) > MAX_SPEED:
                raise WorldError(
                    f"obstacles[{i}].velocity: speed must be <= {MAX_SPEED:g} m/s, "
                    f"got {math.hypot(*ob.velocity):g}"
                )
        if total > MAX_VERTICES:
            raise WorldError(
                f"obstacles: at most {MAX_VERTICES} vertices in all (a box 4, a wall 2 or 4, "
                f"a circle {CIRCLE_VERTICES}, a polygon its points), got {total}"
            )

    @property
    def moving(self) -> bool:
        """True when some obstacle has a velocity."""
        return any(ob.velocity is not None for ob in self.obstacles)

    # --- JSON -----------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Any) -> World:
        """Build and validate a world from its version-1 dict."""
        if not isinstance(d, dict):
            raise WorldError(f"world: must be a JSON object, got {type(d).__name__}")
        unknown = sorted(set(d) - _ALLOWED_KEYS)
        if unknown:
            raise WorldError(f"{unknown[0]}: unknown field (allowed: {sorted(_ALLOWED_KEYS)})")
        if d.get("version", FORMAT_VERSION) != FORMAT_VERSION:
            raise WorldError(f"version: must be {FORMAT_VERSION}, got {d['version']!r}")
        if "arena" not in d:
            raise WorldError("arena: missing (an object with width and height is required)")
        obstacles = d.get("obstacles", [])
        if not isinstance(obstacles, list):
            raise WorldError("obstacles: must be a list")
        _check_count(len(obstacles))  # before parsing them: a huge list costs nothing
        name = d.get("name", "world")
        if not isinstance(name, str):
            raise WorldError(f"name: must be a string, got {name!r}")
        procedural = d.get("procedural", False)
        if not isinstance(procedural, bool):
            raise WorldError(f"procedural: must be true or false, got {procedural!r}")
        generator = d.get("generator", "scatter")
        if not isinstance(generator, str):
            raise WorldError(f"generator: must be a string, got {generator!r}")
        return cls(
            arena=Arena.from_dict(d["arena"]),
            obstacles=[obstacle_from_dict(o, f"obstacles[{i}]") for i, o in enumerate(obstacles)],
            start=None if d.get("start") is None else Pose.from_dict(d["start"]),
            goal=None if d.get("goal") is None else Point.from_dict(d["goal"]),
            name=name,
            procedural=procedural,
            generator=generator,
        )

    def to_dict(self) -> dict[str, Any]:
        """The version-1 dict (``generator`` only where it is not the default, ``scatter``)."""
        d: dict[str, Any] = {
            "version": FORMAT_VERSION,
            "name": self.name,
            "procedural": self.procedural,
            "arena": self.arena.to_dict(),
            "obstacles": [o.to_dict() for o in self.obstacles],
            "start": None if self.start is None else self.start.to_dict(),
            "goal": None if self.goal is None else self.goal.to_dict(),
        }
        if self.generator != "scatter":
            d["generator"] = self.generator
        return d

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> World:
        """Parse JSON text, or read it from a path (a ``Path`` or a string naming a file)."""
        if isinstance(text_or_path, Path) or not str(text_or_path).lstrip().startswith("{"):
            path = Path(text_or_path)
            if not path.is_file():
                raise FileNotFoundError(f"world file not found: {path}")
            text = path.read_text()
        else:
            text = str(text_or_path)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise WorldError(f"world: invalid JSON ({err})") from err
        return cls.from_dict(data)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n")

    # --- presets --------------------------------------------------------------------------
    @staticmethod
    def presets() -> list[str]:
        return list(_PRESETS)

    @classmethod
    def resolve(cls, spec: str | Path | Mapping[str, Any] | World) -> World:
        """The one rule for what names a world, used by the envs, the engine, the CLI and the UI:
        a World is itself; a mapping is a version-1 dict; a string that is a preset name is that
        preset (a preset name wins over a file of that name); any other string, or a Path, is a
        world JSON file, whose errors name it."""
        if isinstance(spec, World):
            return spec
        if isinstance(spec, Mapping):
            return cls.from_dict(dict(spec))
        if isinstance(spec, str) and spec in _PRESETS:
            return cls.preset(spec)
        if not isinstance(spec, str | Path):
            raise WorldError(
                f"world: must be a preset name {list(_PRESETS)}, a path, a dict or a World, "
                f"got {type(spec).__name__}"
            )
        path = Path(spec)
        if not path.is_file():
            raise FileNotFoundError(
                f"world file not found: {str(spec)!r} is neither a file nor a preset "
                f"({', '.join(_PRESETS)})"
            )
        try:
            return cls.from_json(path)
        except WorldError as err:
            raise WorldError(f"{path}: {err}") from None

    @classmethod
    def preset(cls, name: str, seed: int | None = None) -> World:
        """A named world. ``random`` without a seed is procedural (a fresh layout every episode);
        with a ``seed`` it is that one seeded layout, fixed (``procedural`` false), so a seeded
        world means the same obstacles wherever it is used (training, evaluation sets, the UI)."""
        if name not in _PRESETS:
            raise WorldError(f"world: unknown preset {name!r}; presets: {list(_PRESETS)}")
        text = resources.files("lab.sim").joinpath("worlds").joinpath(f"{name}.json").read_text()
        world = cls.from_json(text)
        if world.procedural and seed is not None:
            world = replace(
                world.regenerate(np.random.default_rng(seed)),
                name=f"{name}-{seed}",
                procedural=False,
            )
        return world

    def regenerate(self, rng: np.random.Generator) -> World:
        """A copy with a fresh layout from its generator (for procedural worlds; a generator
        may draw the arena too, lab.sim.layouts)."""
        arena, obstacles = GENERATORS[self.generator](self.arena, rng)
        return replace(self, arena=arena, obstacles=obstacles)


def _check_count(n: int) -> None:
    if n > MAX_OBSTACLES:
        raise WorldError(f"obstacles: at most {MAX_OBSTACLES} obstacles, got {n}")
