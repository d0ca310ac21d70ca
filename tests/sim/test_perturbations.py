"""Evaluation perturbations of the env: speed error and LiDAR noise, default off, validated.

Speed error e drives each step's command times factors uniform in [1 − e, 1 + e] (drawn from
the env's RNG: seeded, the same in a vector env and single envs); off (0), the motion is the
command exactly. Bad values are one-line errors naming the setting and its range.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import NavEnv, NavVecEnv

FORWARD = np.array([1.0, 0.0])  # full speed straight on: 0.22 m/s, 0.022 m a step


def _steps(env: NavEnv, n: int, action: np.ndarray = FORWARD) -> list[float]:
    """Path length driven in each of n steps."""
    env.reset(seed=7)
    out, before = [], 0.0
    for _ in range(n):
        *_, info = env.step(action)
        out.append(info["path_length"] - before)
        before = info["path_length"]
    return out


def test_without_speed_error_the_robot_drives_its_command() -> None:
    assert _steps(NavEnv("empty"), 10) == pytest.approx([0.022] * 10, abs=1e-12)


def test_speed_error_scales_each_step_within_its_bound_and_is_seeded() -> None:
    steps = _steps(NavEnv("empty", speed_error=0.05), 30)
    assert all(0.022 * 0.95 - 1e-12 <= s <= 0.022 * 1.05 + 1e-12 for s in steps)
    assert np.std(steps) > 1e-4  # a fresh factor every step
    assert _steps(NavEnv("empty", speed_error=0.05), 30) == steps  # same seed, same errors


def test_speed_error_turns_the_heading_too() -> None:
    env = NavEnv("empty", speed_error=0.05)
    env.reset(seed=1)
    yaw0 = env.unwrapped.pose[2]
    turned = []
    for _ in range(10):
        env.step(np.array([-1.0, 1.0]))  # turn in place at w_max
        yaw1 = env.unwrapped.pose[2]
        turned.append(abs(math.remainder(yaw1 - yaw0, 2 * math.pi)))
        yaw0 = yaw1
    assert all(2.84 * 0.1 * 0.95 - 1e-9 <= t <= 2.84 * 0.1 * 1.05 + 1e-9 for t in turned)
    assert max(turned) - min(turned) > 1e-4


def test_a_vector_env_draws_the_same_speed_errors_as_single_envs() -> None:
    venv = NavVecEnv(3, worlds="cluttered", speed_error=0.05, shortest_path=False)
    venv.reset(seed=11)
    singles = [NavEnv("cluttered", speed_error=0.05, shortest_path=False) for _ in range(3)]
    for i, env in enumerate(singles):
        env.reset(seed=11 + i)
    actions = np.array([[0.5, 0.2], [1.0, -0.4], [0.0, 0.9]])
    for _ in range(5):
        venv.step(actions)
        for env, a in zip(singles, actions, strict=True):
            env.step(a)
    for i, env in enumerate(singles):
        assert venv.sim.pose(i) == env.unwrapped.pose


@pytest.mark.parametrize("bad", [-0.01, 0.51, math.nan, math.inf, True, "0.05"])
def test_a_bad_speed_error_is_named_with_its_range(bad) -> None:
    with pytest.raises(ValueError, match=r"^speed_error: must be a fraction in \[0, 0.5\], got "):
        NavEnv("empty", speed_error=bad)


@pytest.mark.parametrize("bad", [-0.01, 1.5, math.nan, math.inf, True, "0.03"])
def test_a_bad_lidar_noise_is_named_with_its_range(bad) -> None:
    with pytest.raises(ValueError, match=r"^lidar_noise_std: must be in \[0, 1\] m, got "):
        NavEnv("empty", lidar_noise_std=bad)


def test_lidar_noise_perturbs_hits_only() -> None:
    clean = NavEnv("cluttered", shortest_path=False)
    noisy = NavEnv("cluttered", lidar_noise_std=0.03, shortest_path=False)
    _, a = clean.reset(seed=2)
    _, b = noisy.reset(seed=2)
    diff = b["ranges"] - a["ranges"]
    assert 0.01 < float(np.std(diff)) < 0.06


def _episode_draws(env: NavEnv, seed: int) -> tuple[float, float]:
    """(σ of this episode's LiDAR noise, spread of its speed factors) after a reset."""
    env.reset(seed=seed)
    noise = []
    speeds = []
    for _ in range(40):
        env.step(FORWARD)
        noise.append(env.unwrapped.sim.noise[0].copy())
        speeds.append(env.unwrapped.sim.speed[0].copy())
    return float(np.std(noise)), float(np.max(np.abs(np.asarray(speeds) - 1.0)))


def test_randomized_perturbations_draw_each_episode_within_the_configured_bounds() -> None:
    env = NavEnv("empty", lidar_noise_std=0.04, speed_error=0.08, randomize_perturbations=True)
    draws = [_episode_draws(env, seed) for seed in range(12)]
    sigmas = [s for s, _ in draws]
    errors = [e for _, e in draws]
    assert max(sigmas) <= 0.04 * 1.2 and max(errors) <= 0.08 + 1e-12
    assert np.ptp(sigmas) > 0.01 and np.ptp(errors) > 0.02  # episodes differ
    assert [_episode_draws(env, seed) for seed in range(12)] == draws  # seeded
    sim = env.unwrapped.sim
    assert 0.0 <= sim.noise_std[0] <= 0.04 and 0.0 <= sim.episode_speed_error[0] <= 0.08


def test_fixed_perturbations_are_the_configured_values_every_episode() -> None:
    env = NavEnv("empty", lidar_noise_std=0.04, speed_error=0.08)
    sigmas = [_episode_draws(env, seed)[0] for seed in range(4)]
    assert sigmas == pytest.approx([0.04] * 4, rel=0.15)
    assert env.unwrapped.sim.noise_std[0] == 0.04


def test_randomize_perturbations_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="randomize_perturbations: must be True or False"):
        NavEnv("empty", randomize_perturbations=1)
