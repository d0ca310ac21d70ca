"""lab.algos.sampling: one sampling path for the agents and their exported policies."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lab.algos import Policy, load_policy_state
from lab.algos.sampling import NoiseKind, gaussian, noise_spec, sample_action
from tests.algos.conftest import ALGOS
from tests.algos.test_api import build, roundtrip


@pytest.mark.parametrize("name", ALGOS)
def test_an_exported_policy_samples_exactly_as_its_agent(name, pendulum):
    """From the same generator state, ``agent.act(deterministic=False)`` (the agent's
    exploration; PPO: its rollout draw) and the exported stochastic policy give the same actions,
    bit for bit: both go through lab.algos.sampling. (PPO without observation normalisation,
    whose running statistics the policy stores as float32.)"""
    envs = pendulum(2)
    extra = {"normalize_obs": False} if name == "ppo" else {}
    agent = build(name, envs, **extra)
    agent.learn(envs, 128)
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    policy = load_policy_state(roundtrip(agent.policy().export_state()), deterministic=False)
    policy.generator.set_state(agent.generator.get_state())
    sampled = agent.act(obs, deterministic=False)
    np.testing.assert_array_equal(policy.act(obs), sampled)
    assert not np.array_equal(sampled, agent.act(obs, deterministic=True))


def test_each_kind_draws_from_the_generator_as_documented():
    out = torch.tensor([[0.3, -0.2, -1.0, 0.5]])  # mean [0.3, -0.2]; log σ [-1, 0.5] (STATE)
    mean, log_std = out[:, :2], out[:, 2:]
    eps = torch.randn((1, 2), generator=torch.Generator().manual_seed(4))

    def draw(noise, how):
        return sample_action(out, noise, how, 2, torch.Generator().manual_seed(4))

    state = draw(noise_spec(NoiseKind.STATE), "tanh")
    torch.testing.assert_close(state, torch.tanh(mean + log_std.exp() * eps), rtol=0, atol=0)
    std = torch.tensor([0.5, 0.25])
    pre = draw(noise_spec(NoiseKind.PRE, std.tolist()), "clip")
    torch.testing.assert_close(pre, (mean + std * eps).clamp(-1, 1), rtol=0, atol=0)
    post = draw(noise_spec(NoiseKind.POST, std.tolist()), "tanh")
    torch.testing.assert_close(post, (torch.tanh(mean) + std * eps).clamp(-1, 1), rtol=0, atol=0)
    u, drawn = gaussian(mean, std, torch.Generator().manual_seed(4))
    torch.testing.assert_close(drawn, eps, rtol=0, atol=0)
    torch.testing.assert_close(u, mean + std * eps, rtol=0, atol=0)


def test_noise_metadata_is_plain_data_and_checked():
    assert noise_spec(NoiseKind.STATE) == {"kind": "state"}
    spec = noise_spec(NoiseKind.PRE, [0.5, 0.25])
    assert spec == {"kind": "pre", "std": [0.5, 0.25]} and type(spec["kind"]) is str
    with pytest.raises(ValueError, match="kind 'post' needs std"):
        noise_spec(NoiseKind.POST)
    with pytest.raises(ValueError, match="kind 'state' takes no std"):
        noise_spec(NoiseKind.STATE, [1.0])
    metadata = {"squash": "tanh", "action_shape": [2], "action_low": [-1, -1],
                "action_high": [1, 1], "obs_norm": None}  # fmt: skip
    net = torch.nn.Sequential(torch.nn.Linear(3, 2))
    with pytest.raises(ValueError, match="Policy: noise: kind must be one of state, pre, post"):
        Policy(net, {**metadata, "noise": {"kind": "gaussian"}})
    with pytest.raises(ValueError, match="kind 'pre' needs std with 2 values"):
        Policy(net, {**metadata, "noise": {"kind": "pre", "std": [0.1]}})
