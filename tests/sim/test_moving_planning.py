"""Moving obstacles stay in bounds and off the robot at reset; shortest paths are right."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import Arena, Box, Circle, NavEnv, NavVecEnv, Point, Pose, World, shortest_path_length
from lab.sim.geometry import clearance_np, compile_world


def test_moving_obstacles_stay_inside_and_off_static_shapes() -> None:
    venv = NavVecEnv(8, "moving", seed=0, shortest_path=False)
    venv.reset()
    sim = venv.sim
    static = compile_world(World.preset("moving"), static_only=True)
    start = sim.bodies[:, :, :2].copy()
    rng = np.random.default_rng(0)
    for _ in range(600):
        venv.step(rng.uniform(-1, 1, (8, 2)))
        for i in range(8):
            b = sim.bodies[i, : sim.counts[i, 3]]
            assert (np.abs(b[:, 0]) + b[:, 5] <= 3.7 / 2 + 1e-9).all()
            assert (np.abs(b[:, 1]) + b[:, 6] <= 3.85 / 2 + 1e-9).all()
            assert (clearance_np(static, b[:, :2], walls=False) >= b[:, 4] - 1e-9).all()
            gap = np.hypot(*(b[:, None, :2] - b[None, :, :2]).transpose(2, 0, 1))
            gap -= b[:, None, 4] + b[None, :, 4]
            assert (gap[~np.eye(len(b), dtype=bool)] >= -1e-9).all()  # and off each other
    assert np.abs(sim.bodies[:, :, :2] - start).max() > 0.5  # they really moved


def test_moving_obstacles_never_overlap_the_robot_at_reset() -> None:
    env = NavEnv("moving")
    for seed in range(40):
        env.reset(seed=seed)
        x, y, _ = env.unwrapped.pose
        geom = compile_world(World(env.unwrapped.world.arena, env.unwrapped.current_obstacles()))
        assert clearance_np(geom, np.array([[x, y]]))[0] > 0.105 + 0.1 - 1e-9
        for _ in range(int(seed) * 3):  # let them move before the next reset
            env.step(np.array([-1.0, 0.0], np.float32))


def test_current_obstacles_follow_the_bodies() -> None:
    env = NavEnv(
        {
            "arena": {"width": 4, "height": 4},
            "obstacles": [
                {"kind": "circle", "x": 0.0, "y": 1.0, "radius": 0.1, "velocity": [0.5, 0.0]}
            ],
        }
    )
    env.reset(seed=0, options={"start": {"x": -1.0, "y": -1.0}, "goal": {"x": 1.0, "y": -1.0}})
    for _ in range(10):
        env.step(np.array([-1.0, 0.0], np.float32))
    moved = env.unwrapped.current_obstacles()[0]
    assert moved.x == pytest.approx(0.5) and moved.velocity == (0.5, 0.0)
    for _ in range(40):  # reaches x = 1.9 at t = 3.8 s, then comes back
        env.step(np.array([-1.0, 0.0], np.float32))
    moved = env.unwrapped.current_obstacles()[0]
    assert moved.velocity == (-0.5, 0.0) and moved.x == pytest.approx(2 * 1.9 - 2.5)


def test_shortest_path_straight_and_around_a_circle() -> None:
    empty = World(Arena(6, 6))
    assert shortest_path_length(empty, Pose(-2, 0), Point(2, 1), 0.105) == pytest.approx(
        math.hypot(4, 1)
    )
    world = World(Arena(6, 6), [Circle(0.0, 0.0, 0.5)])
    a, rho = 2.0, 0.5 + 0.105
    exact = 2 * math.sqrt(a * a - rho * rho) + rho * (math.pi - 2 * math.acos(rho / a))
    got = shortest_path_length(world, Pose(-a, 0), Point(a, 0), 0.105)
    assert exact - 1e-9 <= got <= exact * 1.013


def test_shortest_path_around_a_wall_and_unreachable_goals() -> None:
    wall = World(Arena(6, 6), [Box(0.0, 0.0, 0.1, 4.0)])  # tips at y = ±2, gaps of 1 m
    r = 0.105
    got = shortest_path_length(wall, Pose(-1, 0), Point(1, 0), r)
    corner = (0.05, 2.0)  # the path bends round the wall's tip at distance r
    lower = 2 * math.hypot(1 - corner[0], corner[1] + r) - 0.01
    assert lower <= got <= 2 * math.hypot(1.0, 2.0 + r) * 1.013 + 0.1
    split = World(Arena(6, 6), [Box(0.0, 0.0, 0.1, 6.0)])
    assert shortest_path_length(split, Pose(-1, 0), Point(1, 0), r) == math.inf
    assert shortest_path_length(wall, Pose(0.0, 0.0), Point(1, 0), r) == math.inf


def test_escape_path_goes_round_the_wall() -> None:
    escape = World.preset("escape")
    straight = math.hypot(2.0, 1.0)
    length = shortest_path_length(escape, escape.start, escape.goal, 0.105)
    assert straight + 0.2 < length < 2 * straight
    wider = shortest_path_length(escape, escape.start, escape.goal, 0.19)
    assert wider >= length - 1e-9


def _grid_path(world: World, start: Point, goal: Point, radius: float, h: float = 0.02) -> float:
    """Independent check: 8-connected grid Dijkstra over cells whose centre is clear."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    geom = compile_world(world)
    xs = np.arange(-world.arena.width / 2 + h / 2, world.arena.width / 2, h)
    ys = np.arange(-world.arena.height / 2 + h / 2, world.arena.height / 2, h)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = (clearance_np(geom, np.stack([gx.ravel(), gy.ravel()], axis=1)) >= radius).reshape(
        gx.shape
    )
    ids = np.arange(free.size).reshape(free.shape)
    i, j = np.nonzero(free)
    rows, cols, w = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        i2, j2 = i + di, j + dj
        ok = (i2 < free.shape[0]) & (j2 >= 0) & (j2 < free.shape[1])
        ok[ok] = free[i2[ok], j2[ok]]
        rows.append(ids[i[ok], j[ok]])
        cols.append(ids[i2[ok], j2[ok]])
        w.append(np.full(ok.sum(), h * math.hypot(di, dj)))
    n = free.size
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), (n, n))

    def cell(p: Point) -> int:
        return int(ids[int((p.x - xs[0]) / h + 0.5), int((p.y - ys[0]) / h + 0.5)])

    d = dijkstra(graph, directed=False, indices=cell(start))[cell(goal)]
    return float(d)


@pytest.mark.parametrize("seed", range(4))
def test_planner_agrees_with_a_fine_grid_search(seed: int) -> None:
    env = NavEnv("random")
    _, info = env.reset(seed=seed)
    world = env.unwrapped.world
    start, goal = Point(*info["pose"][:2]), Point(*env.unwrapped.goal)
    planned = info["shortest_path"]
    grid = _grid_path(world, start, goal, 0.105)
    # 8-connected grid paths are up to 8.24 % longer than the optimum; the planner is at most
    # 1.3 % longer; cells snap start and goal by up to one cell diagonal each
    assert grid / 1.0824 - 0.06 <= planned <= grid * 1.013 + 0.06


def _mover_world(x: float, vx: float) -> dict:
    return {
        "arena": {"width": 3.0, "height": 3.0},
        "obstacles": [
            {"kind": "circle", "x": 0.0, "y": 0.0, "radius": 0.3},
            {"kind": "circle", "x": x, "y": 0.0, "radius": 0.2, "velocity": [vx, 0.0]},
        ],
        "start": {"x": -1.2, "y": -1.2},
        "goal": {"x": 1.2, "y": -1.2},
    }


def test_a_mover_placed_in_contact_can_leave_it_but_not_go_deeper() -> None:
    still = np.array([-1.0, 0.0], np.float32)
    env = NavEnv(_mover_world(0.4, 0.3))  # overlaps the static circle by 0.1 m, moving away
    env.reset(seed=0)
    for _ in range(10):
        env.step(still)
    assert env.unwrapped.current_obstacles()[1].x == pytest.approx(0.7)
    env = NavEnv(_mover_world(0.4, -0.3))  # the same overlap, moving into it
    env.reset(seed=0)
    env.step(still)
    mover = env.unwrapped.current_obstacles()[1]
    assert mover.x == pytest.approx(0.4) and mover.velocity == (0.3, 0.0)  # bounced, stayed


def test_a_mover_that_hits_the_robot_ends_the_episode_as_a_collision() -> None:
    world = {
        "arena": {"width": 3.0, "height": 3.0},
        "obstacles": [{"kind": "circle", "x": 0.8, "y": 0.0, "radius": 0.1, "velocity": [-0.5, 0]}],
        "start": {"x": 0.0, "y": 0.0, "yaw": 1.5708},
        "goal": {"x": -1.2, "y": 1.2},
    }
    env = NavEnv(world)
    env.reset(seed=0)
    outcomes = []
    for _ in range(20):  # the robot stands; the gap of 0.8 - 0.205 m closes at 0.05 m a step
        *_, terminated, _, info = env.step(np.array([-1.0, 0.0], np.float32))
        outcomes.append(info["outcome"])
        if terminated:
            break
    assert outcomes[-1] == "collision" and set(outcomes[:-1]) == {None}
    assert len(outcomes) == 12  # centres 0.2 m apart after 12 moves: the first overlap


def test_a_mover_blocked_while_sliding_past_a_shape_turns_back_instead_of_freezing() -> None:
    # Its next move ends 0.099 m from the segment's interior, overlapping by 1 mm, with the
    # contact normal across its velocity: before, it was blocked there at every step.
    world = {
        "arena": {"width": 3.0, "height": 3.0},
        "obstacles": [
            {"kind": "segment", "x1": 0.0, "y1": 0.0, "x2": 1.0, "y2": 0.0},
            {"kind": "circle", "x": -0.04, "y": 0.099, "radius": 0.1, "velocity": [0.5, 0.0]},
        ],
        "start": {"x": -1.2, "y": -1.2},
        "goal": {"x": 1.2, "y": -1.2},
    }
    env = NavEnv(world)
    env.reset(seed=0)
    env.step(np.array([-1.0, 0.0], np.float32))
    mover = env.unwrapped.current_obstacles()[1]
    assert mover.x == pytest.approx(-0.04) and mover.velocity == (-0.5, 0.0)
    for _ in range(4):
        env.step(np.array([-1.0, 0.0], np.float32))
    assert env.unwrapped.current_obstacles()[1].x == pytest.approx(-0.04 - 4 * 0.05)


def test_a_moving_polygon_bounces_where_it_touches_the_wall() -> None:
    # Its vertex mean (x = -1.2) is off its bounding box's middle (x = -1.1): half extents
    # taken about the mean would put its left side 0.1 m past where it is.
    triangle = {"kind": "polygon", "points": [[-1.4, 0.0], [-1.4, 0.3], [-0.8, 0.0]]}
    world = {
        "arena": {"width": 3.0, "height": 3.0},
        "obstacles": [{**triangle, "velocity": [-0.1, 0.0]}],
        "start": {"x": 0.8, "y": -1.0},
        "goal": {"x": 0.8, "y": 1.0},
    }
    env = NavEnv(world)
    env.reset(seed=0)
    left = []
    for _ in range(15):
        env.step(np.array([-1.0, 0.0], np.float32))
        moved = env.unwrapped.current_obstacles()[0]
        left.append(min(p[0] for p in moved.points))
    np.testing.assert_allclose(left[:10], -1.4 - 0.01 * np.arange(1, 11), atol=1e-12)
    assert left[10:] == pytest.approx(
        [-1.49, -1.48, -1.47, -1.46, -1.45]
    )  # off the wall at x = -1.5
