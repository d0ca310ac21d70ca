"""The arrays a batched kernel call reads and writes, grouped by what they hold.

``step_batch`` and ``observe_batch`` take these NamedTuples (numba compiles a NamedTuple of
arrays like a struct) instead of two dozen positional arrays whose order every caller had to
repeat. ``BatchSim`` owns the arrays and hands out fresh tuples of them (`scene`, `setup`,
`outputs`), so an array it reallocates is the one the next call sees. The geometry kernels
(``cast_beams``, ``clearance_at`` and their callers) read one env's obstacles as `Shapes` and
a LiDAR's beams as `Beams`, built inside the batched kernels from a row of the scene and from
the setup, or in Python from a ``geometry.Geometry`` (`Shapes.of`). Column layouts: the
``S_*``, ``P_*``, ``T_*``, ``C_*``, ``B_*``, ``G_*``, ``N_*`` and ``A_*`` constants of
``kernels.py`` and the rows of ``geometry.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from lab.sim.geometry import Geometry


class Scene(NamedTuple):
    """Every env's obstacles, padded to the batch's capacities, and its geodesic field."""

    circles: np.ndarray  # [B, C, 3] x, y, r
    boxes: np.ndarray  # [B, O, 6] cx, cy, cos yaw, sin yaw, half width, half height
    segs: np.ndarray  # [B, S, 4] x1, y1, x2, y2
    seg_poly: np.ndarray  # [B, S] the polygon a segment bounds (-1: a bare wall)
    circ_body: np.ndarray  # [B, C] the moving body a shape belongs to (-1: static)
    box_body: np.ndarray  # [B, O]
    seg_body: np.ndarray  # [B, S]
    bodies: np.ndarray  # [B, M, 7] centre, velocity, bounding radius, half extents
    counts: np.ndarray  # [B, 4] circles, boxes, segments, bodies in use
    arena: np.ndarray  # [B, 2] half width, half height
    field: np.ndarray  # [B, ny, nx] geodesic distance to the goal (read when it weighs)
    grid: np.ndarray  # [B, 2] each field's (nx, ny)


class Setup(NamedTuple):
    """What every env of the batch shares, this step's LiDAR noise, and workspace."""

    params: np.ndarray  # [P_*] robot, LiDAR and episode parameters
    weights: np.ndarray  # [T_*] reward weights
    cos_a: np.ndarray  # [n] cos of each beam's angle in the robot frame
    sin_a: np.ndarray  # [n]
    noise: np.ndarray  # [B, n] range noise added to hits
    speed: np.ndarray  # [B, 2] this step's factors on the driven (v, ω); 1 without speed error
    scratch: np.ndarray  # [3, n] ray directions and hit distances of one cast


class Outputs(NamedTuple):
    """What a call writes for each env it touches."""

    ranges: np.ndarray  # [B, n] float32, metres
    obs: np.ndarray  # [B, n + 5] (n + 3 without the previous action) float32
    terms: np.ndarray  # [B, T] reward terms
    rewards: np.ndarray  # [B]
    outcomes: np.ndarray  # [B] int8, OUT_* codes


class Shapes(NamedTuple):
    """One env's obstacles (the first ``nc`` / ``nb`` / ``ns`` rows are in use) and arena."""

    circles: np.ndarray  # [C, 3] C_X, C_Y, C_R
    boxes: np.ndarray  # [O, 6] B_X, B_Y, B_COS, B_SIN, B_HX, B_HY
    segs: np.ndarray  # [S, 4] G_X1, G_Y1, G_X2, G_Y2
    seg_poly: np.ndarray  # [S] the polygon a segment bounds (-1: a bare wall)
    nc: int
    nb: int
    ns: int
    hw: float  # arena half width, half height (walls at ±hw, ±hh)
    hh: float

    @classmethod
    def of(cls, geom: Geometry) -> Shapes:
        """A compiled world's shapes, every row in use."""
        hw, hh = geom.half
        n = len(geom.circles), len(geom.boxes), len(geom.segs)
        return cls(geom.circles, geom.boxes, geom.segs, geom.seg_poly, *n, float(hw), float(hh))


class Beams(NamedTuple):
    """A LiDAR's beams in the robot frame: beam k points at ``first + k * spacing``."""

    cos_a: np.ndarray  # [n]
    sin_a: np.ndarray  # [n]
    first: float  # the first beam's angle (rad)
    spacing: float  # between neighbouring beams (rad; 2π for a single beam)
    full: bool  # the beams go all round (indices wrap)
    rmax: float  # maximum range (m): a beam that hits nothing reads rmax
