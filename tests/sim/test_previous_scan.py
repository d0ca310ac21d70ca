"""`previous_scan`: the observation ends with the previous step's scan, so motion is visible."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from lab.sim import NavEnv, NavVecEnv, ObservationSpec
from lab.sim.scan import ScanLayout, ScanResampler

N = 36  # beams
HEAD = N + 5  # ranges, goal (3), previous action (2)


def test_the_default_observation_is_unchanged() -> None:
    env = NavEnv("moving")
    assert env.observation_space.shape == (HEAD,)
    assert env.observation_spec.previous_scan is False


def test_navenv_passes_gymnasiums_checker() -> None:
    env = NavEnv("moving", previous_scan=True)
    assert env.observation_space.shape == (HEAD + N,)
    check_env(env, skip_render_check=True)


def test_the_tail_is_the_step_befores_scan_and_the_spec_rebuilds_it() -> None:
    env = NavEnv("moving", previous_scan=True, max_episode_steps=60)
    spec = env.observation_spec
    assert spec.previous_scan and spec.size == HEAD + N
    assert spec.layout()[HEAD] == "previous range[0] / 3.5 m"
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=3)
    np.testing.assert_array_equal(obs[HEAD:], obs[:N])  # an episode's first step repeats it
    before, moved = info["ranges"], False
    for _ in range(60):
        action = rng.uniform(-1, 1, 2)
        previous = obs
        obs, _, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs[HEAD:], previous[:N])
        rebuilt = spec.features(info["ranges"], _goal(env), action, previous_ranges=before)
        np.testing.assert_allclose(obs, rebuilt, atol=1e-6)
        moved = moved or not np.array_equal(obs[:N], obs[HEAD:])
        before = info["ranges"]
        if terminated or truncated:
            break
    assert moved  # the robot and the movers change the scan: the two frames differ


def test_envs_left_inactive_keep_their_observation() -> None:
    venv = NavVecEnv(3, "moving", seed=1, autoreset_mode="disabled", previous_scan=True)
    obs, _ = venv.reset()
    active = np.array([True, False, True])
    after, *_ = venv.step(np.full((3, 2), 0.5), active=active)
    np.testing.assert_array_equal(after[1], obs[1])
    np.testing.assert_array_equal(after[active, HEAD:], obs[active, :N])
    again, *_ = venv.step(np.full((3, 2), 0.5))
    np.testing.assert_array_equal(again[1, HEAD:], obs[1, :N])  # env 1's first real step


def test_a_reset_env_starts_its_tail_afresh() -> None:
    venv = NavVecEnv(2, "moving", seed=2, autoreset_mode="disabled", previous_scan=True)
    venv.reset()
    for _ in range(5):
        venv.step(np.full((2, 2), 0.3))
    obs, _ = venv.reset(options={"reset_mask": np.array([True, False])})
    np.testing.assert_array_equal(obs[0, HEAD:], obs[0, :N])
    assert not np.array_equal(obs[1, HEAD:], obs[1, :N])


def test_the_spec_round_trips_and_old_specs_read_false() -> None:
    spec = NavEnv("empty", previous_scan=True).observation_spec
    assert ObservationSpec.from_dict(spec.to_dict()) == spec
    legacy = spec.to_dict()
    del legacy["previous_scan"]  # a checkpoint written before the setting existed
    assert ObservationSpec.from_dict(legacy).previous_scan is False
    with pytest.raises(ValueError, match="previous_ranges: expected 36 beams, got 3"):
        spec.features(np.ones(N), (1.0, 0.0), previous_ranges=np.ones(3))


def test_a_scan_of_another_layout_feeds_both_frames() -> None:
    spec = NavEnv("empty", previous_scan=True).observation_spec
    layout = ScanLayout(360, 0.0, np.radians(1.0), 0.12, 3.5)
    now, before = np.full(360, 2.0), np.full(360, 1.0)
    obs = ScanResampler(spec, layout).observation(now, (1.0, 0.0), previous_scan_ranges=before)
    np.testing.assert_allclose(obs[:N], 2.0 / 3.5, rtol=1e-6)
    np.testing.assert_allclose(obs[HEAD:], 1.0 / 3.5, rtol=1e-6)


def test_bad_values_name_the_setting() -> None:
    with pytest.raises(ValueError, match="previous_scan: must be True or False, got 'yes'"):
        NavEnv("empty", previous_scan="yes")


def _goal(env: NavEnv) -> tuple[float, float]:
    """The goal in the robot frame (x ahead, y left), metres."""
    x, y, yaw = env.pose
    gx, gy = env.goal
    c, s = np.cos(yaw), np.sin(yaw)
    return c * (gx - x) + s * (gy - y), -s * (gx - x) + c * (gy - y)
