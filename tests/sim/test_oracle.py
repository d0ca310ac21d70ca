"""The compiled batch against the plain per-env numpy oracle (lab.sim.oracle), step by step."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from lab.sim import ROBOTS, LidarSpec, NavEnv, Point, Pose, RewardSpec, World
from lab.sim.oracle import OracleNav
from lab.sim.shapes import Obstacle

MIXED = {
    "arena": {"width": 3.0, "height": 2.5},
    "obstacles": [
        {"kind": "polygon", "points": [[0.2, 0.3], [0.8, 0.2], [0.6, 0.9], [0.4, 0.5]]},
        {"kind": "segment", "x1": -1.0, "y1": -0.8, "x2": -0.2, "y2": -0.3},
        {"kind": "segment", "x1": 0.5, "y1": -1.0, "x2": 1.2, "y2": -0.4, "thickness": 0.05},
        {"kind": "circle", "x": -0.8, "y": 0.6, "radius": 0.2},
        {"kind": "box", "x": 1.0, "y": 0.6, "width": 0.3, "height": 0.1, "yaw": 1.0},
    ],
}


@pytest.mark.parametrize(
    ("world", "robot", "beams", "fov", "reward", "previous_action"),
    [
        ("cluttered", "burger", 36, 2 * math.pi, "cimurs", True),
        ("escape", "waffle_pi", 360, 2 * math.pi, "cimurs", True),
        (MIXED, "burger", 24, math.radians(270), "cimurs", True),
        ("escape", "burger", 36, 2 * math.pi, "geodesic", True),
        (MIXED, "waffle_pi", 24, 2 * math.pi, "geodesic", False),
        ("cluttered", "burger", 36, 2 * math.pi, {"path_progress": 1.0, "progress": -1.0}, True),
    ],
)
def test_batch_matches_reference_trajectories(
    world, robot: str, beams: int, fov: float, reward, previous_action: bool
) -> None:
    kwargs = {"robot": robot, "lidar_beams": beams, "lidar_fov": fov, "reward": reward}
    env = NavEnv(world, **kwargs, max_episode_steps=80, previous_action=previous_action)
    w = env.unwrapped.world if isinstance(world, dict) else World.preset(world)
    lidar = LidarSpec(beams=beams, fov=fov)
    ref = OracleNav(
        w,
        ROBOTS[robot],
        lidar,
        RewardSpec.from_config(reward),
        max_episode_steps=80,
        previous_action=previous_action,
    )
    steps, outcomes, _ = _run_side_by_side(env, ref, episodes=6)
    assert steps > 100 and outcomes == 6


def _run_side_by_side(env: NavEnv, ref: OracleNav, episodes: int) -> tuple[int, int, int]:
    """Drive ``env`` and ``ref`` with the same random actions for ``episodes`` episodes and
    check they agree at every step, obstacles included; returns (steps, episodes ended,
    steps on which some moving obstacle was blocked by a contact and stayed put)."""
    rng = np.random.default_rng(1)
    steps = outcomes = blocked = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=episode)
        obstacles = env.unwrapped.current_obstacles()
        assert obstacles == env.unwrapped.world.obstacles  # movers restart every episode
        ref_obs = ref.reset(Pose(*info["pose"]), Point(*env.unwrapped.goal), obstacles)
        np.testing.assert_allclose(obs, ref_obs, atol=1e-6)
        while True:
            action = rng.uniform(-1, 1, 2)
            before = [(m.x, m.y) for m in ref.movers]
            obs, reward, terminated, truncated, info = env.step(action)
            ref_obs, ref_reward, ref_outcome, ref_info = ref.step(action)
            steps += 1
            np.testing.assert_allclose(obs, ref_obs, atol=1e-6)
            np.testing.assert_allclose(info["ranges"], ref_info["ranges"], atol=1e-6)
            assert reward == pytest.approx(ref_reward, abs=1e-9)
            for term, value in ref_info["reward_terms"].items():
                assert info["reward_terms"][term] == pytest.approx(value, abs=1e-9), term
            assert info["outcome"] == ref_outcome
            assert info["pose"] == pytest.approx(ref_info["pose"], abs=1e-12)
            assert info["path_length"] == pytest.approx(ref_info["path_length"], abs=1e-12)
            np.testing.assert_allclose(
                _numbers(env.unwrapped.current_obstacles()),
                _numbers(ref.current_obstacles()),
                atol=1e-6,
            )
            blocked += any(b == (m.x, m.y) for b, m in zip(before, ref.movers, strict=True))
            if terminated or truncated:
                outcomes += 1
                break
    return steps, outcomes, blocked


def _numbers(obstacles: list[Obstacle]) -> np.ndarray:
    """Every coordinate and velocity component of ``obstacles``, flattened, to compare."""
    return np.array([x for ob in obstacles for x in _flatten(ob.to_dict())])


def _flatten(value: Any) -> list[float]:
    if isinstance(value, dict):
        return [x for k, v in value.items() if k != "kind" for x in _flatten(v)]
    if isinstance(value, list | tuple):
        return [x for v in value for x in _flatten(v)]
    return [float(value)]


# Movers of every kind, bouncing off walls and exact static shapes of every kind.
MOVING_SHAPES = {
    "arena": {"width": 3.0, "height": 3.0},
    "obstacles": [
        {"kind": "circle", "x": 0.0, "y": 0.0, "radius": 0.3},
        {"kind": "box", "x": 0.9, "y": 0.9, "width": 0.4, "height": 0.2, "yaw": 0.5},
        {"kind": "polygon", "points": [[-1.0, -0.2], [-0.6, -0.3], [-0.7, 0.1]]},
        {"kind": "segment", "x1": 0.3, "y1": -1.2, "x2": 0.9, "y2": -0.9},
        {"kind": "box", "x": -0.8, "y": 0.8, "width": 0.3, "height": 0.15, "yaw": 0.4,
         "velocity": [0.4, -0.3]},
        {"kind": "segment", "x1": 0.9, "y1": -0.3, "x2": 1.2, "y2": -0.1,
         "velocity": [0.3, -0.4]},
        {"kind": "segment", "x1": -0.3, "y1": -1.0, "x2": 0.1, "y2": -0.9, "thickness": 0.06,
         "velocity": [-0.35, 0.2]},
        {"kind": "polygon", "points": [[0.5, 0.3], [0.8, 0.35], [0.6, 0.6]],
         "velocity": [-0.3, 0.25]},
    ],
}  # fmt: skip

# Movers that meet each other head-on; two placed overlapping a static circle, one moving
# out of it (allowed), one moving into it (blocked: it bounces and stays); one that meets
# two static circles at once and bounces off the deeper contact (listed second).
COLLIDING = {
    "arena": {"width": 3.0, "height": 3.0},
    "obstacles": [
        {"kind": "circle", "x": -0.6, "y": 1.0, "radius": 0.15, "velocity": [0.4, 0.0]},
        {"kind": "circle", "x": 0.0, "y": 1.0, "radius": 0.15, "velocity": [-0.4, 0.05]},
        {"kind": "box", "x": 0.9, "y": -0.2, "width": 0.2, "height": 0.2,
         "velocity": [0.0, 0.4]},
        {"kind": "circle", "x": 0.95, "y": 0.6, "radius": 0.12, "velocity": [0.0, -0.2]},
        {"kind": "circle", "x": -0.5, "y": -0.6, "radius": 0.3},
        {"kind": "circle", "x": -0.1, "y": -0.6, "radius": 0.15, "velocity": [0.3, 0.1]},
        {"kind": "circle", "x": -0.5, "y": -0.24, "radius": 0.1, "velocity": [0.05, -0.3]},
        {"kind": "circle", "x": 0.63, "y": -0.9, "radius": 0.08},
        {"kind": "circle", "x": 0.4, "y": -0.9, "radius": 0.08},
        {"kind": "circle", "x": 0.5, "y": -0.74, "radius": 0.1, "velocity": [0.0, -0.4]},
    ],
}  # fmt: skip


# A long bar sweeping the arena from wall to wall: it hits the robot in most episodes.
SWEEPER = {
    "arena": {"width": 3.0, "height": 3.0},
    "obstacles": [
        {"kind": "box", "x": -1.3, "y": 0.0, "width": 0.1, "height": 2.4, "velocity": [0.3, 0.0]}
    ],
}


@pytest.mark.parametrize(
    ("world", "reward", "dt", "contacts"),
    [
        ("moving", "cimurs", 0.1, 0),
        ("moving", "geodesic", 0.1, 0),
        (MOVING_SHAPES, "cimurs", 0.1, 20),
        (COLLIDING, "default", 0.1, 20),
        (SWEEPER, "default", 0.5, 0),  # the robot's arc is checked at midpoints too
    ],
)
def test_batch_matches_reference_in_moving_worlds(world, reward, dt: float, contacts: int) -> None:
    env = NavEnv(world, reward=reward, max_episode_steps=120, dt=dt)
    w = env.unwrapped.world if isinstance(world, dict) else World.preset(world)
    reward_spec = RewardSpec.from_config(reward)
    ref = OracleNav(w, ROBOTS["burger"], LidarSpec(), reward_spec, dt, max_episode_steps=120)
    steps, outcomes, blocked = _run_side_by_side(env, ref, episodes=12)
    assert steps > 80 and outcomes == 12
    assert blocked >= contacts  # steps on which a contact blocked a mover
