"""The compiled batch against the plain per-env numpy reference, step by step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import ROBOTS, LidarSpec, NavEnv, Point, Pose, RewardSpec, World
from lab.sim.reference import ReferenceNav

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
    ref = ReferenceNav(
        w,
        ROBOTS[robot],
        lidar,
        RewardSpec.from_config(reward),
        max_episode_steps=80,
        previous_action=previous_action,
    )
    rng = np.random.default_rng(1)
    steps = outcomes = 0
    for episode in range(6):
        obs, info = env.reset(seed=episode)
        ref_obs = ref.reset(Pose(*info["pose"]), Point(*env.unwrapped.goal))
        np.testing.assert_allclose(obs, ref_obs, atol=1e-6)
        while True:
            action = rng.uniform(-1, 1, 2)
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
            if terminated or truncated:
                outcomes += 1
                break
    assert steps > 100 and outcomes == 6
