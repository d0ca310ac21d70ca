"""Shared fixtures for the algorithm tests: small envs and vector-env factories."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv

ALGOS = ["ddpg", "td3", "sac", "ppo"]

# Tiny settings so a smoke run takes a fraction of a second.
FAST = {
    "ddpg": {"hidden": (32, 32), "batch_size": 32, "learning_starts": 64},
    "td3": {"hidden": (32, 32), "batch_size": 32, "learning_starts": 64},
    "sac": {"hidden": (32, 32), "batch_size": 32, "learning_starts": 64},
    "ppo": {"hidden": (32, 32), "batch_size": 32, "n_steps": 64, "n_epochs": 2},
}


class IdentityEnv(gym.Env):
    """Observation x ~ U[-1, 1]^d each step; reward −mean((a − 2x)²) for action bounds [-2, 2]
    (so the action-space scaling matters); truncated after ``length`` steps."""

    def __init__(self, dim: int = 2, length: int = 10) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self.action_space = spaces.Box(-2.0, 2.0, (dim,), np.float32)
        self.length = length

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        self.x = self.np_random.uniform(-1, 1, self.observation_space.shape).astype(np.float32)
        return self.x, {}

    def step(self, action):
        reward = -float(np.mean((np.asarray(action) - 2 * self.x) ** 2))
        self.t += 1
        self.x = self.np_random.uniform(-1, 1, self.observation_space.shape).astype(np.float32)
        return self.x, reward, False, self.t >= self.length, {}


class CounterEnv(gym.Env):
    """Deterministic bookkeeping env: obs = [episode index, step index]; an episode lasts
    ``length`` steps and ends by termination when the episode index is even, else by
    truncation. Makes stored transitions checkable by hand."""

    observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, length: int = 3) -> None:
        self.length = length
        self.episode = -1

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array([self.episode, self.t], np.float32)

    def step(self, action):
        self.t += 1
        end = self.t >= self.length
        terminated = end and self.episode % 2 == 0
        return self._obs(), 1.0, terminated, end and not terminated, {}


@pytest.fixture
def make_vec() -> Callable[..., SyncVectorEnv]:
    """``make_vec(env_fn, n=1, mode=NEXT_STEP)`` → a SyncVectorEnv of ``n`` copies."""

    def make(
        env_fn: Callable[[], gym.Env], n: int = 1, mode: AutoresetMode = AutoresetMode.NEXT_STEP
    ):
        return SyncVectorEnv([env_fn for _ in range(n)], autoreset_mode=mode)

    return make


@pytest.fixture
def pendulum() -> Callable[[int], SyncVectorEnv]:
    """``pendulum(n)`` → n Pendulum-v1 envs (NEXT_STEP autoreset)."""
    return lambda n=1: gym.make_vec("Pendulum-v1", num_envs=n, vectorization_mode="sync")
