"""The geodesic goal distance D behind path_progress: exact enough, rebuilt when it must be."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lab.sim.geodesic
from lab.sim import NavEnv, NavVecEnv, World
from lab.sim.geodesic import field_distance, goal_distance_field
from lab.sim.geometry import compile_world

RADIUS = 0.105  # the burger's
FORWARD = np.array([1.0, 0.0], dtype=np.float32)
# a 3 m wall from the bottom wall up to y = 1, between start (-1, 0) and goal (1, 0)
WALL = {
    "arena": {"width": 4.0, "height": 4.0},
    "obstacles": [{"kind": "box", "x": 0.0, "y": -0.5, "width": 0.1, "height": 3.0}],
}


def distance(world: World | dict, goal: tuple[float, float], x: float, y: float) -> float:
    world = world if isinstance(world, World) else World.from_dict(world)
    field = goal_distance_field(compile_world(world, static_only=True), goal, RADIUS)
    ny, nx = field.shape
    return field_distance(field, nx, ny, x, y, goal[0], goal[1])


def reset(env, start: tuple[float, float, float], goal: tuple[float, float]) -> dict:
    options = {"start": dict(zip(["x", "y", "yaw"], start, strict=True))}
    options["goal"] = {"x": goal[0], "y": goal[1]}
    return env.reset(seed=0, options=options)[1]


def test_open_space_distance_is_euclidean() -> None:
    world, goal = World.preset("empty"), (0.9, 0.7)
    field = goal_distance_field(compile_world(world), goal, RADIUS)
    ny, nx = field.shape
    rng = np.random.default_rng(0)
    ratios = []
    for x, y in rng.uniform(-1.6, 1.6, (2000, 2)):
        d = math.hypot(x - goal[0], y - goal[1])
        if d >= 0.3:  # outside the goal disc
            ratios.append(field_distance(field, nx, ny, x, y, *goal) / d)
    assert len(ratios) > 1500
    assert min(ratios) > 0.999 and max(ratios) < 1.03


def detour() -> tuple[float, float]:
    """(length, heading at the start) of the shortest path from (-1, 0) to (1, 0) in WALL: it
    wraps the wall's two top corners (inflated: arcs of radius r) — tangent from the start to
    the left corner's arc, along the arc, over the 0.1 m top, and the mirror image down."""
    corner, start = np.array([-0.05, 1.0]), np.array([-1.0, 0.0])
    d = float(np.hypot(*(start - corner)))
    tangent = math.sqrt(d * d - RADIUS * RADIUS)
    to_start = math.atan2(start[1] - corner[1], start[0] - corner[0]) % (2 * math.pi)
    normal = to_start - math.acos(RADIUS / d)  # corner -> tangent point, upper left
    touch = corner + RADIUS * np.array([math.cos(normal), math.sin(normal)])
    length = 2 * (tangent + RADIUS * (normal - math.pi / 2)) + 0.1
    return length, math.atan2(touch[1] - start[1], touch[0] - start[0])


def test_distance_behind_a_wall_is_the_detour_round_its_end() -> None:
    length, _ = detour()
    geodesic = distance(WALL, (1.0, 0.0), -1.0, 0.0)
    assert geodesic == pytest.approx(length, rel=0.03)
    assert geodesic > 1.5 * 2.0  # much longer than the 2 m straight line


def test_path_progress_is_progress_on_a_straight_drive_in_open_space() -> None:
    env = NavEnv("empty", reward={"path_progress": 1.0}, max_episode_steps=None)
    reset(env, (-1.2, -1.0, math.atan2(2.0, 2.4)), (1.2, 1.0))
    progress, path = [], []
    for _ in range(100):
        _, _, terminated, _, info = env.step(FORWARD)
        if terminated:
            break
        progress.append(info["reward_terms"]["progress"])
        path.append(info["reward_terms"]["path_progress"])
    assert len(path) > 90
    np.testing.assert_allclose(path, progress, rtol=0.03)
    assert sum(path) == pytest.approx(sum(progress), rel=0.02)


def test_path_progress_pays_the_detour_and_restarts_every_episode() -> None:
    env = NavEnv(WALL, reward="geodesic", max_episode_steps=None)
    _, heading = detour()
    reset(env, (-1.0, 0.0, heading), (1.0, 0.0))  # along the detour
    sim = env.unwrapped.sim
    assert sim.path_distance_to_goal(0) == pytest.approx(distance(WALL, (1.0, 0.0), -1, 0))
    terms = env.step(FORWARD)[4]["reward_terms"]
    assert terms["path_progress"] == pytest.approx(0.022, rel=0.05)  # all of the step counts
    assert terms["progress"] < 0.7 * 0.022  # the straight line sees less than that
    up = NavEnv(WALL, reward="geodesic", max_episode_steps=None)
    reset(up, (-1.0, 0.0, math.pi / 2), (1.0, 0.0))
    terms = up.step(FORWARD)[4]["reward_terms"]
    assert terms["progress"] < 0 < terms["path_progress"]  # away from the goal, yet closer
    for _ in range(20):
        env.step(FORWARD)
    reset(env, (-1.0, 0.0, heading), (1.0, 0.0))
    first = env.step(FORWARD)[4]["reward_terms"]["path_progress"]
    assert first == pytest.approx(0.022, rel=0.05)  # D_{t-1} is D at this episode's reset


def count_builds(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    build = lab.sim.geodesic.build_field

    def counted(*args) -> None:
        calls.append(1)
        build(*args)

    monkeypatch.setattr(lab.sim.geodesic, "build_field", counted)
    return calls


def test_set_world_rebuilds_the_field_from_the_robot_on(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = count_builds(monkeypatch)
    env = NavEnv("empty", reward="geodesic", max_episode_steps=None)
    reset(env, (-1.0, 0.0, 0.0), (1.0, 0.0))
    sim = env.unwrapped.sim
    assert sim.path_distance_to_goal(0) == pytest.approx(2.0, rel=0.01) and len(calls) == 1
    env.step(FORWARD)
    wall = dict(WALL, arena={"width": 3.7, "height": 3.85})
    env.unwrapped.set_world(wall)
    assert len(calls) == 2
    x, y, _ = env.unwrapped.pose
    assert sim.path_distance_to_goal(0) == pytest.approx(distance(wall, (1.0, 0.0), x, y))
    assert sim.path_distance_to_goal(0) > 3.0
    terms = env.step(FORWARD)[4]["reward_terms"]  # no jump for the new wall, only the move
    assert abs(terms["path_progress"]) < 0.022


def test_each_layout_and_goal_gets_its_field(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = count_builds(monkeypatch)
    env = NavEnv("random", reward="geodesic")
    seen = []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        got = env.unwrapped.sim.path_distance_to_goal(0)
        seen.append((env.unwrapped.world, env.unwrapped.goal, info["pose"][:2], got))
    assert len(calls) == 4
    fixed = NavEnv("escape", reward="geodesic")  # fixed layout and goal: one field serves
    for seed in range(3):
        fixed.reset(seed=seed)
    assert len(calls) == 5
    for world, goal, pose, got in seen:  # (the reference builds fields too: counted above)
        assert got == pytest.approx(distance(world, goal, *pose), abs=1e-12)


def test_presets_without_the_term_build_no_field(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args) -> None:
        raise AssertionError("a field was built")

    monkeypatch.setattr(lab.sim.geodesic, "build_field", fail)
    venv = NavVecEnv(3, ["random", "escape", "moving"], seed=0, reward="default")
    venv.reset()
    for _ in range(60):
        _, _, _, _, infos = venv.step(np.tile([1.0, 0.3], (3, 1)))
        assert not infos["reward_terms"]["path_progress"].any()
    venv.set_world(1, WALL)
    assert venv.sim.field.shape == (3, 1, 1)
    with pytest.raises(AssertionError, match="a field was built"):
        NavEnv("escape", reward="geodesic").reset(seed=0)


def test_envs_with_one_layout_and_goal_share_one_field_equal_to_their_own() -> None:
    """A batch builds a (layout, goal) field once and copies it (a stress map's 2 000 episodes
    to one goal): every env's field is the one it would build alone, bit for bit."""
    goal = {"goal": {"x": 1.0, "y": 1.0}}
    vec = NavVecEnv(num_envs=3, worlds="cluttered", reward="geodesic", shortest_path=False,
                    autoreset_mode="disabled")  # fmt: skip
    vec.reset(seed=5, options=goal)
    alone = NavEnv("cluttered", reward="geodesic", shortest_path=False)
    alone.reset(seed=5, options=goal)
    nx, ny = vec.sim.grid[2]
    assert len(vec.sim.shared.fields) == 1 and len(vec.sim.shared.masks) == 1
    for i in range(3):
        np.testing.assert_array_equal(vec.sim.field[i, :ny, :nx], alone.sim.field[0, :ny, :nx])
