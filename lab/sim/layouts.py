"""Procedural layout generators: what a ``procedural`` world draws each episode.

A procedural world names its generator (``World.generator``); each episode calls it with the
env's RNG, so the layouts are a pure function of the env's seed.

* ``scatter`` (the ``random`` preset): `random_layout`, two to four circles and as many boxes.
* ``mixed`` (the ``mixed`` preset, the generalist's training world): `mixed_layout`, one family
  drawn per episode with `FAMILIES`' probabilities, in an arena whose sides are drawn too:

  - *scatter* — `random_layout` in a 3.0–4.6 m arena;
  - *walls* — two to four long thin walls (1.0–2.2 m) and corridors (two parallel walls
    0.6–1.0 m apart), with one to three circles or boxes between them;
  - *traps* — one or two U-shaped dead ends (mouth 0.7–1.3 m, depth 0.5–1.1 m) and wedges
    (two long walls meeting at 25–80°, like ``escape``), with a few circles or boxes;
  - *moving* — `random_layout`'s shapes, two to four of them moving at 0.04–0.14 m/s;
  - *large* — sides 1.4–2.0 × the thesis arena's with scatter scaled to the area.

* ``mixed_presets`` (the generalist's training layouts): `mixed_presets_layout`, with
  probability `PRESET_SHARE` one of the `PRESET_LAYOUTS` preset worlds' arena and obstacles
  (their movers included), drawn uniformly, otherwise a ``mixed`` layout. Start and goal are
  drawn anywhere free as for every procedural layout, so a preset's held-out episodes (fixed
  start/goal pairs of their own seeds) stay unseen. At 5 seeds × 1.5M steps it lifted held-out
  escape from 88 to 96 % and moving from 85 to 91 % (experiments/README.md, "The generalist").

Every compound shape (a corridor, a U, a wedge) is placed whole inside its bounding circle, and
bounding circles keep `GAP` m between each other and 0.2 m from the walls, as `random_layout`
places its shapes: the free space stays connected, every opening leads out, so a start and a goal
drawn anywhere free are joined by a path (tests/sim/test_layouts.py plans 300 such pairs). No
family makes rooms with doorways: ``lab.sim.eval_worlds.rooms_world`` stays unseen. Vertex counts
stay within the world format's limits (a mixed layout's worst case is checked there too).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from lab.sim.shapes import Arena, Box, Circle, Obstacle, Segment, translated

GAP = 0.45  # m between bounding circles: wide enough for either robot
WALL_MARGIN = 0.2  # m between a bounding circle and the arena's walls
THESIS_ARENA = Arena(3.7, 3.85)
FAMILIES = {"scatter": 0.1, "walls": 0.2, "traps": 0.3, "moving": 0.3, "large": 0.1}
ARENA_SIDE = (3.0, 4.6)  # m, every family but large
LARGE_SCALE = (1.4, 2.0)  # × the thesis arena's sides
MOVER_SPEED = (0.04, 0.14)  # m/s
WALL_THICKNESS = (0.04, 0.1)  # m
PRESET_LAYOUTS = ("escape", "moving", "cluttered")  # fixed worlds among mixed_presets' layouts
PRESET_SHARE = 0.25  # of mixed_presets' episodes

#: draws a shape's size from the RNG: (bounding radius, build at centre (x, y))
Maker = Callable[[np.random.Generator], tuple[float, Callable[[float, float], list[Obstacle]]]]


def place(arena: Arena, rng: np.random.Generator, makers: list[Maker]) -> list[Obstacle]:
    """Each maker's shape at a uniform free spot: up to 200 tries each, every try a fresh size
    (redrawn at once if it cannot fit the arena) and then centre, kept when its bounding
    circle keeps `GAP` m from those placed and `WALL_MARGIN` m from the walls; a shape that
    never fits is left out."""
    placed: list[tuple[float, float, float]] = []
    out: list[Obstacle] = []
    hw, hh = arena.width / 2, arena.height / 2
    for maker in makers:
        for _ in range(200):
            bound, build = maker(rng)
            if bound + WALL_MARGIN >= min(hw, hh):
                continue  # too big for this arena: draw another size
            x = float(rng.uniform(-hw + bound + WALL_MARGIN, hw - bound - WALL_MARGIN))
            y = float(rng.uniform(-hh + bound + WALL_MARGIN, hh - bound - WALL_MARGIN))
            if all(math.hypot(x - px, y - py) >= bound + pb + GAP for px, py, pb in placed):
                placed.append((x, y, bound))
                out.extend(build(x, y))
                break
    return out


def circle(rng: np.random.Generator) -> tuple[float, Callable[[float, float], list[Obstacle]]]:
    """A disc of radius 0.1–0.3 m (`random_layout`'s)."""
    r = float(rng.uniform(0.1, 0.3))
    return r, lambda x, y: [Circle(x, y, r)]


def box(rng: np.random.Generator) -> tuple[float, Callable[[float, float], list[Obstacle]]]:
    """A box of sides 0.05–0.8 m at any yaw (`random_layout`'s)."""
    w, h = float(rng.uniform(0.05, 0.8)), float(rng.uniform(0.05, 0.8))
    yaw = float(rng.uniform(-math.pi, math.pi))
    return math.hypot(w, h) / 2, lambda x, y: [Box(x, y, w, h, yaw)]


def random_layout(
    arena: Arena, rng: np.random.Generator, counts: tuple[int, int] = (2, 5)
) -> list[Obstacle]:
    """``counts[0]`` to ``counts[1] - 1`` circles (two to four by default) and as many boxes,
    each count drawn alone, placed by `place`."""
    n_circles, n_boxes = int(rng.integers(*counts)), int(rng.integers(*counts))
    return place(arena, rng, [circle] * n_circles + [box] * n_boxes)


def _rotated(x: float, y: float, yaw: float, points: list[tuple[float, float]]):
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * px - s * py, y + s * px + c * py) for px, py in points]


def _walls(x, y, yaw, thickness, ends: list[tuple[float, float, float, float]]):
    """Thick segments given in the shape's frame, placed at (x, y) turned by ``yaw``."""
    out: list[Obstacle] = []
    for x1, y1, x2, y2 in ends:
        (a, b), (c, d) = _rotated(x, y, yaw, [(x1, y1), (x2, y2)])
        out.append(Segment(a, b, c, d, thickness))
    return out


def long_wall(rng: np.random.Generator):
    """One straight wall 1.0–2.2 m long."""
    length, t = float(rng.uniform(1.0, 2.2)), float(rng.uniform(*WALL_THICKNESS))
    yaw = float(rng.uniform(-math.pi, math.pi))
    half = length / 2
    return half + t, lambda x, y: _walls(x, y, yaw, t, [(-half, 0.0, half, 0.0)])


def corridor(rng: np.random.Generator):
    """Two parallel walls 1.2–2.0 m long, 0.6–1.0 m apart (a corridor to drive through)."""
    length, width = float(rng.uniform(1.2, 2.0)), float(rng.uniform(0.6, 1.0))
    t, yaw = float(rng.uniform(*WALL_THICKNESS)), float(rng.uniform(-math.pi, math.pi))
    half, side = length / 2, width / 2
    ends = [(-half, -side, half, -side), (-half, side, half, side)]
    return math.hypot(half, side) + t, lambda x, y: _walls(x, y, yaw, t, ends)


def u_trap(rng: np.random.Generator):
    """A U: a back wall 0.7–1.3 m wide and two arms 0.5–1.1 m deep, open on one side."""
    mouth, depth = float(rng.uniform(0.7, 1.3)), float(rng.uniform(0.5, 1.1))
    t, yaw = float(rng.uniform(*WALL_THICKNESS)), float(rng.uniform(-math.pi, math.pi))
    w, d = mouth / 2, depth / 2
    ends = [(-w, -d, w, -d), (-w, -d, -w, d), (w, -d, w, d)]
    return math.hypot(w, d) + t, lambda x, y: _walls(x, y, yaw, t, ends)


def wedge(rng: np.random.Generator):
    """Two walls 1.2–2.2 m long from one corner, 25–80° apart (``escape``'s kind of trap)."""
    a, b = float(rng.uniform(1.2, 2.6)), float(rng.uniform(1.2, 2.6))
    angle = math.radians(float(rng.uniform(25.0, 80.0)))
    t, yaw = float(rng.uniform(*WALL_THICKNESS)), float(rng.uniform(-math.pi, math.pi))
    tips = [(a, 0.0), (b * math.cos(angle), b * math.sin(angle))]
    cx, cy = sum(p[0] for p in tips) / 3, sum(p[1] for p in tips) / 3  # the corner's triangle
    ends = [(-cx, -cy, px - cx, py - cy) for px, py in tips]
    bound = max(math.hypot(ex, ey) for *_, ex, ey in ends) + t
    bound = max(bound, math.hypot(cx, cy) + t)
    return bound, lambda x, y: _walls(x, y, yaw, t, ends)


def moving(maker: Maker) -> Maker:
    """``maker``'s shape moving in a uniform direction at `MOVER_SPEED`."""

    def make(rng: np.random.Generator):
        bound, build = maker(rng)
        speed = float(rng.uniform(*MOVER_SPEED))
        heading = float(rng.uniform(-math.pi, math.pi))
        v = (speed * math.cos(heading), speed * math.sin(heading))
        return bound, lambda x, y: [translated(ob, 0.0, 0.0, v) for ob in build(x, y)]

    return make


def _pick(rng: np.random.Generator, options: list[Maker], n: int) -> list[Maker]:
    return [options[int(rng.integers(len(options)))] for _ in range(n)]


def mixed_layout(arena: Arena, rng: np.random.Generator) -> tuple[Arena, list[Obstacle]]:
    """One `mixed` layout (module docstring): its arena and obstacles. ``arena`` is unused:
    the families draw their own."""
    del arena
    names = list(FAMILIES)
    family = names[int(rng.choice(len(names), p=list(FAMILIES.values())))]
    if family == "large":
        scale = float(rng.uniform(*LARGE_SCALE))
        area = Arena(THESIS_ARENA.width * scale, THESIS_ARENA.height * scale)
        low = round(1.5 * scale * scale)
        return area, random_layout(area, rng, counts=(low, 2 * low + 1))
    area = Arena(float(rng.uniform(*ARENA_SIDE)), float(rng.uniform(*ARENA_SIDE)))
    if family == "scatter":
        return area, random_layout(area, rng)
    if family == "moving":
        statics = _pick(rng, [circle, box], int(rng.integers(0, 4)))
        movers = _pick(rng, [moving(circle), moving(box)], int(rng.integers(2, 5)))
        return area, place(area, rng, movers + statics)
    if family == "walls":
        walls = _pick(rng, [long_wall, long_wall, corridor], int(rng.integers(2, 5)))
        return area, place(area, rng, walls + _pick(rng, [circle, box], int(rng.integers(1, 4))))
    traps = _pick(rng, [u_trap, wedge], int(rng.integers(1, 3)))
    return area, place(area, rng, traps + _pick(rng, [circle, box], int(rng.integers(0, 3))))


@functools.cache
def preset_layout(name: str) -> tuple[Arena, tuple[Obstacle, ...]]:
    """The arena and obstacles of preset world ``name``, read once."""
    from lab.sim.world import World  # here, not at the top: lab.sim.world imports this module

    world = World.preset(name)
    return world.arena, tuple(world.obstacles)


def mixed_presets_layout(arena: Arena, rng: np.random.Generator) -> tuple[Arena, list[Obstacle]]:
    """One `mixed_presets` layout (module docstring): a preset world's with probability
    `PRESET_SHARE`, else `mixed_layout`'s."""
    if rng.uniform() < PRESET_SHARE:
        area, obstacles = preset_layout(PRESET_LAYOUTS[int(rng.integers(len(PRESET_LAYOUTS)))])
        return area, list(obstacles)
    return mixed_layout(arena, rng)


GENERATORS: dict[str, Callable[[Arena, np.random.Generator], tuple[Arena, list[Obstacle]]]] = {
    "scatter": lambda arena, rng: (arena, random_layout(arena, rng)),
    "mixed": mixed_layout,
    "mixed_presets": mixed_presets_layout,
}
