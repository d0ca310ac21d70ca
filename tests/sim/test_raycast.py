"""Ray casting: compiled kernel ≡ numpy reference ≡ an independent brute-force ray march."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath

from lab.sim import Arena, Box, Circle, LidarSpec, Polygon, Segment, World
from lab.sim.batch_arrays import Beams, Shapes
from lab.sim.geometry import Geometry, clearance_np, compile_world
from lab.sim.kernels import cast_beams, clearance_at
from lab.sim.oracle import cast_rays_np


def cast_rays(geom: Geometry, x: float, y: float, yaw: float, lidar: LidarSpec) -> np.ndarray:
    """The compiled kernel (what the envs run) for ``lidar``'s beams at one pose, 0 inside a
    solid: the production twin of ``cast_rays_np``."""
    n = lidar.beams
    angles = lidar.angles()
    spacing = lidar.spacing if n > 1 else 2.0 * math.pi
    full = lidar.full_circle or n == 1
    beams = Beams(np.cos(angles), np.sin(angles), lidar.first_angle, spacing, full, lidar.range_max)
    scratch = np.empty((3, n))
    cast_beams(x, y, yaw, Shapes.of(geom), beams, scratch)
    _, inside = clearance_at(x, y, Shapes.of(geom))
    out = scratch[2]
    return np.zeros(n) if inside <= 0 else out


def inside_any(world: World, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Brute-force membership in walls or solids, written independently of lab.sim."""
    hw, hh = world.arena.width / 2, world.arena.height / 2
    inside = (np.abs(px) >= hw) | (np.abs(py) >= hh)
    for ob in world.obstacles:
        if isinstance(ob, Circle):
            inside |= (px - ob.x) ** 2 + (py - ob.y) ** 2 <= ob.radius**2
        elif isinstance(ob, Box):
            c, s = math.cos(ob.yaw), math.sin(ob.yaw)
            lx, ly = c * (px - ob.x) + s * (py - ob.y), -s * (px - ob.x) + c * (py - ob.y)
            inside |= (np.abs(lx) <= ob.width / 2) & (np.abs(ly) <= ob.height / 2)
        elif isinstance(ob, Polygon):
            pts = np.stack([px.ravel(), py.ravel()], axis=1)
            inside |= MplPath(np.array(ob.points)).contains_points(pts).reshape(px.shape)
    return inside


def boundary_points(world: World, spacing: float = 5e-4) -> np.ndarray:
    """Points every ``spacing`` m along every surface: walls, circles and shape edges."""
    hw, hh = world.arena.width / 2, world.arena.height / 2
    loops = [[(hw, hh), (-hw, hh), (-hw, -hh), (hw, -hh)]]
    out = []
    for ob in world.obstacles:
        if isinstance(ob, Circle):
            a = np.linspace(0, 2 * np.pi, int(2 * np.pi * ob.radius / spacing) + 8)
            out.append(np.stack([ob.x + ob.radius * np.cos(a), ob.y + ob.radius * np.sin(a)], 1))
        else:
            loops.append(ob.vertices())
    for loop in loops:
        v = np.array(loop)
        for p, q in zip(v, np.roll(v, -1, axis=0), strict=True):
            t = np.linspace(0, 1, int(np.hypot(*(q - p)) / spacing) + 2)[:, None]
            out.append(p + (q - p) * t)
    return np.concatenate(out)


def brute_cast(
    world: World, x: float, y: float, yaw: float, angles: np.ndarray, rmax: float, h: float = 2e-3
) -> np.ndarray:
    """March each ray in steps of h, then bisect the first entry to 1e-10."""
    theta = yaw + angles
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    t = np.arange(0.0, rmax + h, h)
    ins = inside_any(world, x + d[:, :1] * t, y + d[:, 1:] * t)
    hit = ins.any(axis=1)
    first = np.argmax(ins, axis=1)
    hi = t[first]
    lo = np.where(first > 0, t[np.maximum(first - 1, 0)], 0.0)
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        m_in = inside_any(world, x + d[:, 0] * mid, y + d[:, 1] * mid)
        hi, lo = np.where(m_in, mid, hi), np.where(m_in, lo, mid)
    out = np.where(first == 0, 0.0, hi)
    return np.where(hit, np.minimum(out, rmax), rmax)


def random_world(rng: np.random.Generator) -> World:
    obstacles = []
    for _ in range(int(rng.integers(1, 7))):
        kind = rng.integers(3)
        x, y = rng.uniform(-1.6, 1.6, 2)
        if kind == 0:
            obstacles.append(Circle(x, y, rng.uniform(0.05, 0.5)))
        elif kind == 1:
            obstacles.append(
                Box(
                    x,
                    y,
                    rng.uniform(0.03, 0.9),
                    rng.uniform(0.03, 0.9),
                    rng.uniform(-math.pi, math.pi),
                )
            )
        else:
            k = int(rng.integers(3, 7))
            ang = np.sort(rng.uniform(0, 2 * math.pi, k))
            r = rng.uniform(0.1, 0.5, k)
            obstacles.append(
                Polygon(
                    tuple(
                        zip(
                            (x + r * np.cos(ang)).tolist(),
                            (y + r * np.sin(ang)).tolist(),
                            strict=True,
                        )
                    )
                )
            )
    # wide enough that every obstacle (centre within ±1.6 m, reach 0.5 m) overlaps the arena
    return World(Arena(rng.uniform(4.2, 5.0), rng.uniform(4.2, 5.0)), obstacles)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    beams=st.sampled_from([1, 7, 36, 360]),
    fov=st.sampled_from([2 * math.pi, math.pi, 1.0]),
)
def test_kernel_matches_reference_and_brute_force(seed: int, beams: int, fov: float) -> None:
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    geom = compile_world(world)
    lidar = LidarSpec(beams=beams, fov=fov, range_min=0.0)
    hw, hh = world.arena.width / 2, world.arena.height / 2
    x, y = rng.uniform(-hw + 0.01, hw - 0.01), rng.uniform(-hh + 0.01, hh - 0.01)
    yaw = rng.uniform(-math.pi, math.pi)
    kernel = cast_rays(geom, x, y, yaw, lidar)
    reference = cast_rays_np(geom, x, y, yaw, lidar.angles(), lidar.range_max)
    np.testing.assert_allclose(kernel, reference, atol=1e-9)
    brute = brute_cast(world, x, y, yaw, lidar.angles(), lidar.range_max)
    assert (kernel <= brute + 1e-6).all(), "the kernel saw past a real surface"
    missed = np.flatnonzero(brute > kernel + 1e-6)  # brute marching skipped a grazing chord?
    theta = yaw + lidar.angles()
    for k in missed:  # then the kernel's hit must really touch a solid: march finely there
        t = kernel[k] + np.linspace(0.0, 4e-3, 4001)
        assert inside_any(world, x + t * math.cos(theta[k]), y + t * math.sin(theta[k])).any()


def _world(*obstacles, size: float = 4.0) -> World:
    return World(Arena(size, size), list(obstacles))


def _beam0(world: World, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> float:
    return float(cast_rays(compile_world(world), x, y, yaw, LidarSpec(beams=4, range_min=0))[0])


def test_robot_touching_wall_reads_its_radius() -> None:
    world = _world()
    x = 2.0 - 0.105
    assert _beam0(world, x=x) == pytest.approx(0.105, abs=1e-12)
    ranges = cast_rays(compile_world(world), x, 0.0, 0.0, LidarSpec(beams=4, range_min=0))
    np.testing.assert_allclose(ranges, [0.105, 2.0, 3.5, 2.0], atol=1e-12)  # 3.895 m > range


def test_ray_tangent_to_circle_hits_at_the_tangent_point() -> None:
    assert _beam0(_world(Circle(1.0, 0.5, 0.5))) == pytest.approx(1.0, abs=1e-12)
    assert _beam0(_world(Circle(1.0, 0.5 + 1e-9, 0.5))) == pytest.approx(2.0)  # just misses


def test_beam_through_polygon_vertex_and_box_corner() -> None:
    tri = Polygon(((1.0, 0.0), (1.5, 0.5), (1.5, -0.5)))
    assert _beam0(_world(tri)) == pytest.approx(1.0, abs=1e-12)
    diamond = Box(1.0 + math.sqrt(0.125), 0.0, 0.5, 0.5, math.pi / 4)  # a corner at (1, 0)
    assert _beam0(_world(diamond)) == pytest.approx(1.0, abs=1e-9)


def test_thin_and_zero_thickness_segments_are_seen() -> None:
    assert _beam0(_world(Segment(1.0, -1.0, 1.0, 1.0))) == pytest.approx(1.0, abs=1e-12)
    assert _beam0(_world(Segment(1.0, -1.0, 1.0, 1.0, thickness=0.032))) == pytest.approx(
        0.984, abs=1e-12
    )


def test_obstacles_beyond_range_read_max_range() -> None:
    world = _world(Circle(4.5, 0.0, 0.3), Box(0.0, 4.2, 1.0, 0.4), size=10.0)
    ranges = cast_rays(compile_world(world), 0.0, 0.0, 0.0, LidarSpec(beams=360))
    assert (ranges == 3.5).all()


def test_origin_inside_a_solid_reads_zero() -> None:
    for ob in (
        Circle(0.1, 0.0, 0.3),
        Box(0.1, 0.0, 0.5, 0.5),
        Polygon(((-0.2, -0.2), (0.3, -0.1), (0.0, 0.4))),
    ):
        geom = compile_world(_world(ob))
        assert (cast_rays(geom, 0.0, 0.0, 0.3, LidarSpec()) == 0).all()
        assert clearance_np(geom, np.zeros((1, 2)), walls=False)[0] < 0


def test_beam_angles_layout() -> None:
    full = LidarSpec(beams=36).angles()
    np.testing.assert_allclose(full, 2 * np.pi * np.arange(36) / 36)
    half = LidarSpec(beams=5, fov=math.pi).angles()
    np.testing.assert_allclose(half, [-math.pi / 2, -math.pi / 4, 0, math.pi / 4, math.pi / 2])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_clearance_compiled_matches_reference_and_sign_matches_membership(seed: int) -> None:
    from lab.sim.episodes import clearance

    rng = np.random.default_rng(seed)
    world = random_world(rng)
    geom = compile_world(world)
    hw, hh = world.arena.width / 2, world.arena.height / 2
    pts = np.stack([rng.uniform(-hw, hw, 500), rng.uniform(-hh, hh, 500)], axis=1)
    compiled, reference = clearance(geom, pts), clearance_np(geom, pts)
    np.testing.assert_allclose(compiled, reference, atol=1e-12)
    inside = inside_any(world, pts[:, 0], pts[:, 1])
    clear = np.abs(reference) > 1e-9  # away from surfaces, the sign says inside or out
    np.testing.assert_array_equal((reference < 0)[clear], inside[clear])
    # and outside the solids clearance is the distance to the nearest surface (sampled densely
    # here); inside, only its sign matters (overlapping solids make depth ill-defined)
    surface = boundary_points(world)
    for k in np.flatnonzero(reference > 0)[:40]:
        nearest = np.hypot(*(surface - pts[k]).T).min()
        assert abs(reference[k] - nearest) < 3e-4
