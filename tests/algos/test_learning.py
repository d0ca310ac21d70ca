"""Learning checks with honest thresholds: the algorithms must actually learn.

Identity-style env (conftest.IdentityEnv): the best action is 2·obs, reward −mean((a − 2x)²);
a random policy scores about −2.7 per step, a learned one close to 0. SAC on Pendulum-v1 must
reach a mean deterministic return ≥ −400 (random ≈ −1200, RL Zoo's SAC ≈ −150 at 20k steps).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from lab.algos import make_agent
from tests.algos.conftest import IdentityEnv

pytestmark = pytest.mark.slow

_OFF = {
    "hidden": (64, 64),
    "batch_size": 64,
    "learning_starts": 200,
    "gamma": 0.5,
    "learning_rate": 1e-3,
}
IDENTITY = {
    "ddpg": (_OFF, 1500),
    "td3": (_OFF, 1500),
    "sac": (_OFF, 1500),
    "ppo": (
        {"n_steps": 128, "batch_size": 64, "n_epochs": 5, "gamma": 0.5, "learning_rate": 3e-3},
        8000,
    ),
}


@pytest.mark.parametrize("name", sorted(IDENTITY))
def test_learns_the_identity_task(name, make_vec):
    hparams, steps = IDENTITY[name]
    envs = make_vec(lambda: IdentityEnv(dim=2), n=2)
    agent = make_agent(
        name, envs.single_observation_space, envs.single_action_space, num_envs=2, seed=0, **hparams
    )
    agent.learn(envs, steps)
    obs = np.random.default_rng(0).uniform(-1, 1, (500, 2)).astype(np.float32)
    reward = -np.mean((agent.act(obs, deterministic=True) - 2 * obs) ** 2)
    assert reward > -0.15, f"{name}: mean reward {reward:.3f} (random ≈ -2.7)"


def evaluate(policy, episodes: int = 5) -> float:
    env = gym.make("Pendulum-v1")
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=1000 + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.parametrize("bf16", [False, True], ids=["fp32", "bf16"])
def test_sac_solves_pendulum(bf16):
    envs = gym.make_vec("Pendulum-v1", num_envs=1, vectorization_mode="sync")
    agent = make_agent(
        "sac", envs.single_observation_space, envs.single_action_space, seed=0,
        hidden=(64, 64), batch_size=128, learning_rate=1e-3, learning_starts=500, bf16=bf16,
    )  # fmt: skip
    agent.learn(envs, 5000)
    score = evaluate(agent.policy())
    assert score >= -400, f"SAC (bf16={bf16}) on Pendulum: mean return {score:.0f} after 5000 steps"
