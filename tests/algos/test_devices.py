"""Agent.to(device): the CPU path is the same run bit for bit; bf16 stays on the CPU."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lab.algos import make_agent


@pytest.mark.parametrize("name", ["sac", "td3", "ddpg", "ppo"])
def test_agent_to_cpu_changes_nothing(pendulum, name) -> None:
    kw = {"hidden": (16,), "batch_size": 16}
    kw.update({"n_steps": 32} if name == "ppo" else {"learning_starts": 32})
    runs = []
    for device in (None, "cpu"):
        envs = pendulum(2)
        agent = make_agent(name, envs.single_observation_space, envs.single_action_space,
                           num_envs=2, seed=1, **kw)  # fmt: skip
        if device is not None:
            assert agent.to(device) is agent and agent.device == torch.device("cpu")
        agent.learn(envs, 200)
        runs.append(agent.policy().act(np.linspace(-1, 1, 6, dtype=np.float32).reshape(2, 3)))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bf16_stays_on_the_cpu(pendulum) -> None:
    envs = pendulum(1)
    agent = make_agent("sac", envs.single_observation_space, envs.single_action_space, bf16=True)
    with pytest.raises(ValueError, match="bf16: CPU only"):
        agent.to("cuda")
