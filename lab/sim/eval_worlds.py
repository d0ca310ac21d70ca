"""World generators for evaluation only: families no training world is drawn from.

``random_layout`` (lab.sim.layouts, the ``random`` preset) scatters circles and boxes; a policy
trained on it is measured on layouts it never saw, but of the family it trained on. These
generators make other families, each a pure function of its seed (the same seed, the same
world, on every machine), and none is a preset, so nothing trains on them by accident:

* `rooms_world` — the thesis arena (3.70 × 3.85 m) split into a grid of 2 to 6 rooms by thick
  interior walls with doorways. Every wall between two neighbouring rooms is cut into one
  piece per room pair; the pieces on a random spanning tree of the rooms always have a door
  (so every room is reachable from every other), the others one with probability
  ``EXTRA_DOOR``, else they are solid (dead ends, detours). Doors are 0.55–0.80 m wide, at
  least 0.1 m plus the wall's thickness from a junction (narrower where a piece is too short
  for that). Half the rooms hold one small obstacle kept 0.5 m from the walls and 0.5 m from
  the room's doors.
* `large_world` — an arena twice the thesis arena's side (7.40 × 7.70 m, four times the area)
  with 6–12 circles and 6–12 boxes of ``random_layout``'s sizes and gaps (a little sparser
  than ``random``: its 2–4 of each on a quarter of the area would be 16–32 obstacles, more
  than the world format's vertex limit holds).

Start and goal are left to each episode's sampling (which, with the planner on, only draws
pairs joined by a collision-free path).
"""

from __future__ import annotations

import math

import numpy as np

from lab.sim.layouts import THESIS_ARENA, random_layout
from lab.sim.shapes import Arena, Box, Circle, Obstacle, Segment
from lab.sim.world import World

GRIDS = ((2, 1), (1, 2), (2, 2), (3, 1), (1, 3), (3, 2), (2, 3))  # (columns, rows) of rooms
DOOR_WIDTH = (0.55, 0.8)  # m
WALL_THICKNESS = (0.04, 0.1)  # m
EXTRA_DOOR = 0.5  # chance that a wall piece off the spanning tree has a door too
FURNITURE = 0.5  # chance that a room holds one obstacle
_FURNITURE_WALL_GAP = 0.5  # m between a room's obstacle and its walls (the waffle_pi: 0.38 m)
_FURNITURE_DOOR_GAP = 0.5  # m between a room's obstacle and its doors' centres


def rooms_world(seed: int) -> World:
    """Rooms with doorways (module docstring), a pure function of ``seed``."""
    rng = np.random.default_rng(seed)
    arena = THESIS_ARENA
    hw, hh = arena.width / 2, arena.height / 2
    cols, rows = GRIDS[int(rng.integers(len(GRIDS)))]
    xs = _cuts(rng, -hw, hw, cols)
    ys = _cuts(rng, -hh, hh, rows)
    t = float(rng.uniform(*WALL_THICKNESS))
    # wall pieces: ("v", i, j) parts room (i, j) from (i + 1, j), ("h", i, j) from (i, j + 1)
    pieces = [("v", i, j) for i in range(cols - 1) for j in range(rows)]
    pieces += [("h", i, j) for i in range(cols) for j in range(rows - 1)]
    tree = _spanning_tree(rng, cols, rows)
    obstacles: list[Obstacle] = []
    doors: dict[tuple[int, int], list[tuple[float, float]]] = {}
    for piece in pieces:
        kind, i, j = piece
        if kind == "v":
            x, lo, hi = xs[i + 1], ys[j], ys[j + 1]
            rooms = ((i, j), (i + 1, j))
        else:
            x, lo, hi = ys[j + 1], xs[i], xs[i + 1]
            rooms = ((i, j), (i, j + 1))
        door = piece in tree or rng.random() < EXTRA_DOOR
        spans = [(lo, hi)]
        if door:
            width = min(float(rng.uniform(*DOOR_WIDTH)), hi - lo - 2 * (t + 0.1))
            edge = t + 0.1 + width / 2
            centre = lo + edge + float(rng.random()) * max(0.0, hi - lo - 2 * edge)
            spans = [(lo, centre - width / 2), (centre + width / 2, hi)]
            at = (x, centre) if kind == "v" else (centre, x)
            for room in rooms:
                doors.setdefault(room, []).append(at)
        for a, b in spans:
            if kind == "v":
                obstacles.append(Segment(x, a, x, b, t))
            else:
                obstacles.append(Segment(a, x, b, x, t))
    for i in range(cols):
        for j in range(rows):
            if rng.random() < FURNITURE:
                item = _furniture(
                    rng, (xs[i], xs[i + 1]), (ys[j], ys[j + 1]), doors.get((i, j), [])
                )
                if item is not None:
                    obstacles.append(item)
    return World(arena=arena, obstacles=obstacles, name=f"rooms-{seed}")


def _cuts(rng: np.random.Generator, lo: float, hi: float, n: int) -> list[float]:
    """n + 1 boundaries from lo to hi: the inner ones evenly spaced, jittered ±10 % of a room
    (so a room's side is at least 0.8 of 3.7 / 3 m, room for the narrowest door)."""
    size = (hi - lo) / n
    inner = [lo + k * size + float(rng.uniform(-0.1, 0.1)) * size for k in range(1, n)]
    return [lo, *inner, hi]


def _spanning_tree(rng: np.random.Generator, cols: int, rows: int) -> set[tuple[str, int, int]]:
    """The wall pieces of a random spanning tree of the room grid (randomised depth-first)."""
    seen = {(0, 0)}
    stack = [(0, 0)]
    tree: set[tuple[str, int, int]] = set()
    while stack:
        i, j = stack[-1]
        steps = [
            (di, dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < cols and 0 <= j + dj < rows and (i + di, j + dj) not in seen
        ]
        if not steps:
            stack.pop()
            continue
        di, dj = steps[int(rng.integers(len(steps)))]
        ni, nj = i + di, j + dj
        tree.add(("v", min(i, ni), j) if di else ("h", i, min(j, nj)))
        seen.add((ni, nj))
        stack.append((ni, nj))
    return tree


def _furniture(
    rng: np.random.Generator,
    xr: tuple[float, float],
    yr: tuple[float, float],
    doors: list[tuple[float, float]],
) -> Obstacle | None:
    """One circle or box inside a room, clear of its walls and doors (None if none fits)."""
    for _ in range(30):
        if rng.random() < 0.5:
            radius = float(rng.uniform(0.1, 0.22))
            shape: tuple[float, ...] = (radius,)
            bound = radius
        else:
            w, h = float(rng.uniform(0.1, 0.5)), float(rng.uniform(0.1, 0.5))
            shape = (w, h, float(rng.uniform(-math.pi, math.pi)))
            bound = math.hypot(w, h) / 2
        margin = bound + _FURNITURE_WALL_GAP
        if xr[1] - xr[0] <= 2 * margin or yr[1] - yr[0] <= 2 * margin:
            continue
        x = float(rng.uniform(xr[0] + margin, xr[1] - margin))
        y = float(rng.uniform(yr[0] + margin, yr[1] - margin))
        if all(math.hypot(x - dx, y - dy) >= bound + _FURNITURE_DOOR_GAP for dx, dy in doors):
            return Circle(x, y, shape[0]) if len(shape) == 1 else Box(x, y, *shape)
    return None


LARGE_ARENA = Arena(2 * THESIS_ARENA.width, 2 * THESIS_ARENA.height)
LARGE_COUNTS = (6, 13)  # circles and boxes each: integers in [6, 13)


def large_world(seed: int) -> World:
    """The double-size arena with scattered circles and boxes (module docstring)."""
    rng = np.random.default_rng(seed)
    obstacles = random_layout(LARGE_ARENA, rng, counts=LARGE_COUNTS)
    return World(arena=LARGE_ARENA, obstacles=obstacles, name=f"large-{seed}")
