"""Trajectory fans: jittered starts where the robot fits, sampled episodes, seeded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lab.algos import Policy
from lab.server import checkpoint_config, load_policy, trajectory_fan
from lab.server.fan import jittered_starts
from lab.sim import World

SHIPPED = Path(__file__).resolve().parents[2] / "lab/policies/cluttered.pt"
START = {"x": -1.0, "y": 0.0, "yaw": 0.0}
GOAL = {"x": 1.0, "y": 1.0}


def test_jittered_starts_fit_and_spread() -> None:
    world = World.preset("cluttered")
    starts = jittered_starts(world, START, GOAL, 12, 0.2, 0.3, seed=1)
    assert len(starts) == 12 and starts[0] == START
    xy = np.array([[s["x"], s["y"]] for s in starts])
    assert xy.std(axis=0).min() > 0.05
    assert starts == jittered_starts(world, START, GOAL, 12, 0.2, 0.3, seed=1)


def test_fans_by_jitter_and_by_sampling_are_seeded() -> None:
    kwargs = checkpoint_config(SHIPPED).env_kwargs()
    world = World.preset("cluttered")
    fan = trajectory_fan(load_policy(SHIPPED), world, START, GOAL, 8, kwargs, seed=2)
    assert fan is not None and len(fan.starts) == 8
    assert fan.runs.paths is not None and fan.runs.paths.shape[1] == 8
    assert sum(fan.count(k) for k in ("goal", "collision", "timeout")) == 8
    assert fan.count("goal") >= 6  # the shipped policy drives cluttered
    sampled = [
        trajectory_fan(
            load_policy(SHIPPED, deterministic=False, seed=5),
            world,
            START,
            GOAL,
            6,
            kwargs,
            jitter_m=0.0,
            jitter_rad=0.0,
            seed=5,
        )
        for _ in range(2)
    ]
    a, b = (s.runs.paths for s in sampled)
    np.testing.assert_array_equal(a, b)  # same seed, same fan
    assert all(s == START for s in sampled[0].starts)
    assert not np.allclose(a[10, 0], a[10, 1])  # one start, different noise per episode


def test_bad_fan_settings_name_the_field() -> None:
    world = World.preset("empty")
    with pytest.raises(ValueError, match=r"rollouts: must be a whole number in 1..256, got 0"):
        trajectory_fan(load_policy(SHIPPED), world, START, GOAL, 0)
    with pytest.raises(ValueError, match=r"jitter_m: must be in 0..1, got 2"):
        trajectory_fan(load_policy(SHIPPED), world, START, GOAL, 4, jitter_m=2.0)
    with pytest.raises(ValueError, match=r"start: the robot does not fit at \(2.00, 0.00\)"):
        trajectory_fan(
            load_policy(SHIPPED), world, {"x": 2.0, "y": 0.0}, GOAL, 4, jitter_m=0.0, jitter_rad=0.0
        )


def test_a_sampling_checkpoint_policy_is_its_exported_policy_seeded() -> None:
    """load_policy(deterministic=False): the checkpoint's exported Policy sampling from its own
    generator (nothing of the agent rebuilt); the same seed, the same actions."""
    first = load_policy(SHIPPED, deterministic=False, seed=3)
    assert isinstance(first, Policy) and not first.deterministic
    obs = np.random.default_rng(0).uniform(0, 1, (8, *first.metadata["obs_shape"]))
    obs = obs.astype(np.float32)
    again = load_policy(SHIPPED, deterministic=False, seed=3).act(obs)
    np.testing.assert_array_equal(first.act(obs), again)
    assert not np.array_equal(again, load_policy(SHIPPED, deterministic=False, seed=4).act(obs))
    assert not np.array_equal(again, load_policy(SHIPPED).act(obs))
