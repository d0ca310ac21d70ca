"""The versioned observation spec: version 2 is arena-independent, version 1 is the old one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import GOAL_RANGE, NavEnv, NavVecEnv, ObservationSpec, World

START = {"x": -0.5, "y": 0.0, "yaw": 0.3}
GOAL = {"x": 1.5, "y": 0.8}


def _empty(width: float, height: float) -> World:
    return World.from_dict({"version": 1, "arena": {"width": width, "height": height}})


def _obs(world: World, **kwargs) -> np.ndarray:
    env = NavEnv(world, lidar_range=(0.12, 1.0), **kwargs)
    obs, _ = env.reset(seed=0, options={"start": START, "goal": GOAL})
    return obs


def test_version_2_does_not_depend_on_the_arena() -> None:
    # the LiDAR (1 m) sees no wall in either arena: every feature is the same
    small, hall = _obs(_empty(4.2, 3.3)), _obs(_empty(20.0, 16.0))
    np.testing.assert_array_equal(small, hall)
    d = math.hypot(2.0, 0.8)
    assert small[36] == pytest.approx(d / GOAL_RANGE)
    far = NavEnv(_empty(20.0, 16.0), goal_range=2.0)
    obs, _ = far.reset(seed=0, options={"start": START, "goal": GOAL})
    assert obs[36] == 1.0  # clipped beyond goal_range


def test_version_1_divides_by_the_arena_diagonal() -> None:
    small = _obs(_empty(4.2, 3.3), obs_version=1)
    hall = _obs(_empty(20.0, 16.0), obs_version=1)
    d = math.hypot(2.0, 0.8)
    assert small[36] == pytest.approx(d / math.hypot(4.2, 3.3))
    assert hall[36] == pytest.approx(d / math.hypot(20.0, 16.0))


def test_spec_describes_the_env_and_rebuilds_its_observations() -> None:
    env = NavEnv("cluttered", lidar_beams=24, lidar_fov=math.pi, goal_range=4.0)
    spec = env.observation_spec
    assert (spec.version, spec.beams, spec.goal_range, spec.size) == (2, 24, 4.0, 29)
    np.testing.assert_allclose(spec.beam_angles, env.beam_angles, atol=1e-6)
    assert ObservationSpec.from_dict(spec.to_dict()) == spec
    assert len(spec.layout()) == spec.size
    obs, info = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        x, y, yaw = info["pose"]
        gx, gy = env.goal[0] - x, env.goal[1] - y
        local = (math.cos(yaw) * gx + math.sin(yaw) * gy, -math.sin(yaw) * gx + math.cos(yaw) * gy)
        prev = obs[-2:]
        np.testing.assert_allclose(
            spec.features(info["ranges"], local, prev), obs, atol=1e-6, rtol=1e-6
        )
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2))
        if terminated or truncated:
            break
    v1 = NavEnv("cluttered", obs_version=1).observation_spec
    assert v1.goal_range is None and v1.arena_diagonal == pytest.approx(math.hypot(3.7, 3.85))


def test_vector_env_takes_the_same_settings() -> None:
    venv = NavVecEnv(2, "cluttered", obs_version=1, shortest_path=False)
    env = NavEnv("cluttered", obs_version=1, shortest_path=False)
    obs, _ = venv.reset(seed=5)
    single, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs[0], single)
    assert venv.observation_spec == env.observation_spec


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"obs_version": 3}, "obs_version: must be one of (1, 2), got 3"),
        ({"obs_version": True}, "obs_version"),
        ({"goal_range": 0.0}, "goal_range: must be in (0, 1000] m, got 0.0"),
        ({"goal_range": math.inf}, "goal_range"),
    ],
)
def test_bad_settings_name_the_argument(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        NavEnv("empty", **kwargs)
