"""Geodesic goal distance D(p): the shortest collision-free path length to the goal, on a grid.

The ``path_progress`` reward term pays D_{t−1} − D_t, progress along the shortest path instead
of straight towards the goal, so a detour around a wall is not punished. D is privileged
training-time shaping: the policy's observation stays mapless.

The arena is covered by square cells of ``CELL`` m centred on the origin (74 × 77 = 5,698
cells for the 3.7 × 3.85 m presets). ``free_mask`` (once per layout) marks a cell blocked when
its centre lies within one robot radius of a *static* obstacle or an arena wall (clearance
<= r, the collision rule); moving obstacles are ignored, as the shortest-path planner ignores
them. ``build_field`` (once per goal) runs Dijkstra from the goal — with Dial's bucket queue,
exact because no move is shorter than a bucket — over 32-neighbour moves (every step (a, b)
with |a|, |b| <= 3 and gcd(a, b) = 1) that cross free cells only (touching a blocked cell's
corner counts as crossing). This metric overestimates a straight line by at most
1/cos(18.4°/2) − 1 = 1.3 % (8 neighbours: 8.2 %, 16: 2.7 %); round the end of a wall the
detour comes out ~2 % long (the path keeps to free cell centres). The free cells within
``SEED_CELLS`` cells of the goal start at their exact Euclidean distance, so D is accurate
near the goal too.

Per step (``field_distance``) D(p) is the bilinear interpolation of the four cell centres
around p, renormalised over those that are reachable (blocked and unreachable ones carry
``inf``). If none of the four is reachable — the robot squeezes past a corner narrower than a
cell, or the goal cannot be reached from here — D is the best ``D(c) + |p − c|`` over reachable
cells c within two cells of p, and beyond that the Euclidean distance to the goal.

Cost on the default arena (2-core CPU shared with training, so min / median of 500):
``build_field`` 0.55 / 1.0 ms per goal, ``free_mask`` 0.2–0.7 ms per layout (empty,
cluttered, escape); so a reset costs ~1 ms more, ~1.5 ms for a procedural layout. A lookup is
a handful of flops inside the step kernel. ``BatchSim`` builds fields only when
``path_progress`` has a non-zero weight, and keeps one while its layout and goal stay (fixed
goals, as in ``escape``, build once).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lab.sim.batch_arrays import Shapes
from lab.sim.geometry import Geometry
from lab.sim.jit import kernel
from lab.sim.kernels import clearance_points

CELL = 0.05  # m, grid spacing
SEED_CELLS = 3.0  # free cells this many cells from the goal start at their Euclidean distance
_REACH = 3  # moves (a, b) with |a|, |b| <= _REACH
_BUCKETS = 8  # > the longest move (sqrt(13) cells) + 1: Dial's ring of distance buckets


def grid_shape(half_width: float, half_height: float) -> tuple[int, int]:
    """(nx, ny) cells covering an arena of the given half extents."""
    return (
        max(2, math.ceil(2.0 * half_width / CELL - 1e-9)),
        max(2, math.ceil(2.0 * half_height / CELL - 1e-9)),
    )


def _crossed(a: int, b: int) -> list[tuple[int, int]]:
    """Cells (other than both ends) that the segment between the centres of cell (0, 0) and
    cell (a, b) passes through or touches (Liang–Barsky clipping against each cell square)."""
    out = []
    for i in range(min(0, a), max(0, a) + 1):
        for j in range(min(0, b), max(0, b) + 1):
            if (i, j) in ((0, 0), (a, b)):
                continue
            lo, hi = 0.0, 1.0
            for p, q in ((-a, -(i - 0.5)), (a, i + 0.5), (-b, -(j - 0.5)), (b, j + 0.5)):
                q += 1e-9  # a touched corner counts
                if p == 0:
                    if q < 0:
                        lo, hi = 1.0, 0.0
                elif p < 0:
                    lo = max(lo, q / p)
                else:
                    hi = min(hi, q / p)
            if lo <= hi:
                out.append((i, j))
    return out


def _moves() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MOVES [K, 2] (di, dj), MOVE_LENGTH [K] (m) and CROSSED [K, C, 2] padded with (0, 0)
    (cell (0, 0) is the start, always free, so padding never blocks a move)."""
    moves = [
        (a, b)
        for a in range(-_REACH, _REACH + 1)
        for b in range(-_REACH, _REACH + 1)
        if (a, b) != (0, 0) and math.gcd(a, b) == 1
    ]
    crossed = [_crossed(a, b) for a, b in moves]
    width = max(len(c) for c in crossed)
    table = np.zeros((len(moves), width, 2), dtype=np.int64)
    for k, cells in enumerate(crossed):
        for c, cell in enumerate(cells):
            table[k, c] = cell
    lengths = np.array([CELL * math.hypot(a, b) for a, b in moves])
    return np.array(moves, dtype=np.int64), lengths, table


MOVES, MOVE_LENGTH, CROSSED = _moves()


@kernel
def build_field(free, gx, gy, moves, lengths, crossed, field):
    """Fill ``field`` (the grid of ``free``) with D to (gx, gy) at every cell centre: inf where
    blocked or unreachable."""
    ny, nx = free.shape
    x0, y0 = -0.5 * (nx - 1) * CELL, -0.5 * (ny - 1) * CELL
    for j in range(ny):
        for i in range(nx):
            field[j, i] = np.inf
    # Dial's buckets of width CELL (the shortest move): a cell popped from bucket b cannot be
    # improved by another cell of bucket b, so each bucket is final in any order; moves span
    # fewer than _BUCKETS buckets, so a ring of them suffices. Entries are linked lists.
    cap = nx * ny * (moves.shape[0] + 1)
    cell, dist, after = np.empty(cap, np.int64), np.empty(cap), np.empty(cap, np.int64)
    head = np.full(_BUCKETS, -1, np.int64)
    n = 0
    reach = int(math.ceil(SEED_CELLS)) + 1  # noqa: RUF046 (numba: float)
    ci, cj = int(round((gx - x0) / CELL)), int(round((gy - y0) / CELL))  # noqa: RUF046
    for j in range(max(cj - reach, 0), min(cj + reach + 1, ny)):
        for i in range(max(ci - reach, 0), min(ci + reach + 1, nx)):
            d = math.hypot(x0 + i * CELL - gx, y0 + j * CELL - gy)
            if free[j, i] and d <= SEED_CELLS * CELL:
                field[j, i] = d
                b = int(d / CELL) % _BUCKETS
                cell[n], dist[n], after[n], head[b] = j * nx + i, d, head[b], n
                n += 1
    pending, current = n, 0
    while pending > 0:
        e = head[current % _BUCKETS]
        if e < 0:
            current += 1
            continue
        head[current % _BUCKETS] = after[e]
        pending -= 1
        du, u = dist[e], cell[e]
        uj, ui = u // nx, u % nx
        if du > field[uj, ui]:
            continue
        for k in range(moves.shape[0]):
            vi, vj = ui + moves[k, 0], uj + moves[k, 1]
            if vi < 0 or vi >= nx or vj < 0 or vj >= ny or not free[vj, vi]:
                continue
            nd = du + lengths[k]
            if nd >= field[vj, vi]:
                continue
            ok = True
            for c in range(crossed.shape[1]):
                if not free[uj + crossed[k, c, 1], ui + crossed[k, c, 0]]:
                    ok = False
                    break
            if ok:
                field[vj, vi] = nd
                b = int(nd / CELL) % _BUCKETS
                cell[n], dist[n], after[n], head[b] = vj * nx + vi, nd, head[b], n
                n += 1
                pending += 1


@kernel
def field_distance(field, nx, ny, x, y, gx, gy):
    """D at (x, y) from a field built by ``build_field`` whose grid is the leading [ny, nx]
    of ``field``: bilinear over the reachable corners, else via a reachable cell within two
    cells, else the Euclidean distance to the goal (gx, gy)."""
    x0, y0 = -0.5 * (nx - 1) * CELL, -0.5 * (ny - 1) * CELL
    fx, fy = (x - x0) / CELL, (y - y0) / CELL
    i0 = min(max(int(math.floor(fx)), 0), nx - 2)  # noqa: RUF046 (numba: float)
    j0 = min(max(int(math.floor(fy)), 0), ny - 2)  # noqa: RUF046
    tx = min(max(fx - i0, 0.0), 1.0)
    ty = min(max(fy - j0, 0.0), 1.0)
    wsum, vsum = 0.0, 0.0
    for dj in range(2):
        for di in range(2):
            v = field[j0 + dj, i0 + di]
            if v < np.inf:
                w = (tx if di else 1.0 - tx) * (ty if dj else 1.0 - ty)
                wsum += w
                vsum += w * v
    if wsum > 0.0:
        return vsum / wsum
    best = np.inf
    for j in range(max(j0 - 2, 0), min(j0 + 4, ny)):
        for i in range(max(i0 - 2, 0), min(i0 + 4, nx)):
            v = field[j, i]
            if v < np.inf:
                best = min(best, v + math.hypot(x0 + i * CELL - x, y0 + j * CELL - y))
    if best < np.inf:
        return best
    return math.hypot(gx - x, gy - y)


def free_mask(geom: Geometry, radius: float) -> np.ndarray:
    """Free cells [ny, nx] of ``geom``'s grid for a robot of ``radius`` (compile the world with
    ``static_only=True``): a cell is free when its centre is more than ``radius`` from every
    obstacle and wall. One mask serves every goal in that layout."""
    nx, ny = grid_shape(*geom.half)
    xs = (np.arange(nx) - 0.5 * (nx - 1)) * CELL
    ys = (np.arange(ny) - 0.5 * (ny - 1)) * CELL
    centres = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)  # row-major: [j, i]
    clearance = np.empty(len(centres))
    clearance_points(centres, Shapes.of(geom), clearance)
    return (clearance > radius).reshape(ny, nx)


def goal_distance_field(geom: Geometry, goal: tuple[float, float], radius: float) -> np.ndarray:
    """The field [ny, nx] of D to ``goal`` for a robot of ``radius`` in ``geom``'s static
    obstacles (compile the world with ``static_only=True``)."""
    free = free_mask(geom, radius)
    field = np.empty(free.shape)
    build_field(free, float(goal[0]), float(goal[1]), MOVES, MOVE_LENGTH, CROSSED, field)
    return field


SHARED = 16  # free masks or fields a batch keeps for its other envs (a 20 m arena's: 1.3 MB)


class SharedFields:
    """The free masks and distance fields of a batch's envs, shared: envs with one layout (and
    goal) get copies of one, built once. A layout is its static Geometry object (compiled once
    per layout, immutable); the last `SHARED` masks and fields are kept, so memory is bounded
    whatever the layouts."""

    def __init__(self) -> None:
        self.masks: dict[int, tuple[Geometry, np.ndarray]] = {}
        self.fields: dict[tuple[int, tuple[float, float]], tuple[Geometry, np.ndarray]] = {}

    def mask(self, static: Geometry, radius: float) -> np.ndarray:
        """`free_mask` of ``static`` for ``radius`` (one robot per batch: the radius is fixed)."""
        hit = self.masks.get(id(static))
        if hit is None or hit[0] is not static:
            hit = (static, free_mask(static, radius))
            _remember(self.masks, id(static), hit)
        return hit[1]

    def fill(
        self, static: Geometry, free: np.ndarray, goal: tuple[float, float], out: np.ndarray
    ) -> None:
        """Write the distance field of ``free`` (``static``'s mask) to ``goal`` into ``out``:
        a copy of one built before, bit for bit the same function of the same inputs."""
        hit = self.fields.get((id(static), goal))
        if hit is not None and hit[0] is static:
            out[:] = hit[1]
            return
        build_field(free, goal[0], goal[1], MOVES, MOVE_LENGTH, CROSSED, out)
        _remember(self.fields, (id(static), goal), (static, out.copy()))


def _remember(cache: dict[Any, Any], key: Any, value: Any) -> None:
    """Keep ``value`` under ``key``, forgetting the oldest entry beyond `SHARED`."""
    cache[key] = value
    if len(cache) > SHARED:
        del cache[next(iter(cache))]
