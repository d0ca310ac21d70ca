"""lab's TD3 and DDPG learning steps equal Stable-Baselines3's, update for update.

Both agents start from the same weights (SB3's, copied into lab's networks) and train on the
same fixed minibatch with target-policy noise off (the only random part of these updates), so
after several updates — including TD3's delayed actor and target updates — every weight must
agree to float rounding. This pins down the update itself; a different learning curve at
equal settings then has to come from the loop around it (or from the seeds)."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch
from torch import nn

from lab.algos import make_agent
from lab.algos.buffers import Batch

sb3 = pytest.importorskip("stable_baselines3")
pytest.importorskip("stable_baselines3.common.logger")

UPDATES = 4
BATCH = 64


def _linears(seq: nn.Module) -> list[nn.Linear]:
    return [m for m in seq.modules() if isinstance(m, nn.Linear)]


def _copy_actor(src: nn.Module, dst: nn.Module) -> None:
    for a, b in zip(_linears(src), _linears(dst), strict=True):
        b.weight.copy_(a.weight)
        b.bias.copy_(a.bias)


def _copy_critics(src, dst) -> None:
    """SB3's list of q-networks -> lab's CriticEnsemble (weights [n, in, out])."""
    for k, layer in enumerate(dst.layers):
        for i, q in enumerate(src.q_networks):
            lin = _linears(q)[k]
            layer.weight[i].copy_(lin.weight.T)
            layer.bias[i, 0].copy_(lin.bias)


def _critic_weights(src) -> list[torch.Tensor]:
    return [torch.stack([_linears(q)[k].weight.T for q in src.q_networks]) for k in range(3)]


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_updates_match_stable_baselines3_on_the_same_batch(algo: str) -> None:
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    env = gym.make("Pendulum-v1")
    common = {"learning_rate": 1e-3, "batch_size": BATCH, "gamma": 0.99, "tau": 0.005}
    spaces = (env.observation_space, env.action_space)
    sb3_common = {"policy_kwargs": {"net_arch": [32, 32]}, "seed": 0, "device": "cpu", **common}
    if algo == "td3":
        ours = make_agent("td3", *spaces, hidden=(32, 32), policy_noise=0.0, **common)
        theirs = sb3.TD3("MlpPolicy", env, target_policy_noise=0.0, **sb3_common)
    else:
        ours = make_agent("ddpg", *spaces, hidden=(32, 32), **common)
        theirs = sb3.DDPG("MlpPolicy", env, **sb3_common)
    with torch.no_grad():
        _copy_actor(theirs.actor.mu, ours.actor.net)
        _copy_actor(theirs.actor_target.mu, ours.actor_target.net)
        _copy_critics(theirs.critic, ours.critic)
        _copy_critics(theirs.critic_target, ours.critic_target)
    start = [w.detach().clone() for w in (ours.actor.net[0].weight, ours.critic.layers[0].weight)]

    g = torch.Generator().manual_seed(1)
    obs, next_obs = torch.randn(BATCH, 3, generator=g), torch.randn(BATCH, 3, generator=g)
    actions = torch.rand(BATCH, 1, generator=g) * 2 - 1
    rewards = torch.randn(BATCH, generator=g)
    terminated = (torch.rand(BATCH, generator=g) < 0.2).float()
    samples = ReplayBufferSamples(obs, actions, next_obs, terminated[:, None], rewards[:, None])
    theirs.replay_buffer.sample = lambda *args, **kwargs: samples
    theirs.set_logger(configure(None, []))
    theirs._current_progress_remaining = 1.0
    theirs.train(gradient_steps=UPDATES, batch_size=BATCH)

    # SB3 counts an update before its delay check (actor at updates 2, 4); lab after.
    ours.num_updates = 1 if algo == "td3" else 0
    discount = torch.full((BATCH,), ours.cfg.gamma)
    for _ in range(UPDATES):
        ours._update(Batch(obs, actions, rewards, next_obs, terminated, discount))
        ours.num_updates += 1

    pairs = [
        *zip(_linears(theirs.actor.mu), _linears(ours.actor.net), strict=True),
        *zip(_linears(theirs.actor_target.mu), _linears(ours.actor_target.net), strict=True),
    ]
    for a, b in pairs:
        torch.testing.assert_close(b.weight, a.weight, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(b.bias, a.bias, rtol=1e-5, atol=1e-6)
    for net_a, net_b in ((theirs.critic, ours.critic), (theirs.critic_target, ours.critic_target)):
        for w_a, layer in zip(_critic_weights(net_a), net_b.layers, strict=True):
            torch.testing.assert_close(layer.weight, w_a, rtol=1e-5, atol=1e-6)
    now = (ours.actor.net[0].weight, ours.critic.layers[0].weight)
    assert all(not torch.equal(a, b) for a, b in zip(start, now, strict=True))  # they learned
