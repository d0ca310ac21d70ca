"""The points where the thesis library and its peers went wrong, checked by hand."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode
from test_api import build

from lab.algos.buffers import Batch, RolloutBuffer
from lab.algos.networks import CriticEnsemble, EnsembleLinear
from tests.algos.conftest import CounterEnv

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]


def stored_transitions(agent):
    b = agent.buffer
    n = len(b)
    return [
        (tuple(b.obs[i].tolist()), tuple(b.next_obs[i].tolist()), float(b.terminated[i]))
        for i in range(n)
    ]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["ddpg", "td3", "sac"])
def test_buffer_holds_true_transitions_with_termination_flags(name, mode, make_vec):
    """No reset step is stored, next_obs is the episode's final observation, and only
    termination (never truncation) is flagged terminal. Both autoreset modes agree."""
    envs = make_vec(lambda: CounterEnv(length=3), n=2, mode=mode)
    agent = build(name, envs, learning_starts=10_000)
    agent.learn(envs, 2 * (12 if mode is AutoresetMode.NEXT_STEP else 9))
    expected = []
    for episode in range(3):
        for t in range(3):
            end = t + 1 == 3
            expected.append(((episode, t), (episode, t + 1), float(end and episode % 2 == 0)))
    got = stored_transitions(agent)
    # Two envs stepping in lockstep: each transition appears twice, interleaved.
    assert got[0::2] == expected and got[1::2] == expected


def test_ddpg_target_bootstraps_truncation_but_not_termination(make_vec):
    """y = r for terminated transitions; y = r + γ Q'(s', μ'(s')) otherwise."""
    envs = make_vec(lambda: CounterEnv())
    agent = build("ddpg", envs, gamma=0.9)
    gen = torch.Generator().manual_seed(0)
    obs, next_obs = torch.randn(2, 2, generator=gen), torch.randn(2, 2, generator=gen)
    actions, rewards = torch.rand(2, 1, generator=gen) * 2 - 1, torch.tensor([1.0, -2.0])
    terminated = torch.tensor([1.0, 0.0])
    with torch.no_grad():
        q = agent.critic(obs, actions)[0]
        bootstrap = agent.critic_target(next_obs, agent.actor_target(next_obs))[0]
    y = torch.stack([rewards[0], rewards[1] + 0.9 * bootstrap[1]])
    discount = torch.full((2,), 0.9)
    metrics = agent._update(Batch(obs, actions, rewards, next_obs, terminated, discount))
    assert float(metrics["critic_loss"]) == pytest.approx(float((q - y).square().mean()), rel=1e-6)


def test_ensemble_linear_equals_independent_linears():
    layer = EnsembleLinear(2, 5, 3)
    x = torch.randn(7, 5)
    out = layer(x)
    for i in range(2):
        torch.testing.assert_close(out[i], x @ layer.weight[i] + layer.bias[i, 0])


@pytest.mark.parametrize("name", ["td3", "sac"])
def test_twin_critics_start_and_stay_independent(name, pendulum):
    envs = pendulum(1)
    agent = build(name, envs)
    critic = agent.critic
    assert isinstance(critic, CriticEnsemble) and critic.n == 2
    w = critic.layers[0].weight
    assert not torch.equal(w[0], w[1]), "twin critics initialised identically"
    obs, act = torch.randn(64, 3), torch.rand(64, 1) * 2 - 1
    before = critic(obs, act).detach()
    agent.learn(envs, 400)
    after = critic(obs, act).detach()
    assert not torch.allclose(after, before)
    # Both changed, and differently: each critic has its own parameters and gradient.
    gap_before, gap_after = before[0] - before[1], after[0] - after[1]
    assert not torch.allclose(gap_before, gap_after)
    assert (after[0] - after[1]).abs().mean() > 1e-3


def test_sac_policy_delay_updates_actor_and_temperature_on_every_dth_critic_update(pendulum):
    """policy_delay = 2: every update moves the critics and their targets; the actor and α
    move on updates 0, 2, 4, ... only (the num_updates count the agent keeps)."""
    agent = build("sac", pendulum(1), policy_delay=2)
    g = torch.Generator().manual_seed(0)
    obs, actions, rewards, next_obs = (
        torch.randn(32, *d, generator=g) for d in ((3,), (1,), (), (3,))
    )
    batch = Batch(
        obs, actions.clamp(-1, 1), rewards, next_obs, torch.zeros(32), torch.full((32,), 0.99)
    )
    for n in range(4):
        agent.num_updates = n
        actor = [p.detach().clone() for p in agent.actor.parameters()]
        log_alpha = agent.temperature.log_alpha.detach().clone()
        critic = agent.critic.layers[0].weight.detach().clone()
        target = agent.critic_target.layers[0].weight.detach().clone()
        metrics = agent._update(batch)
        moved = not all(
            torch.equal(a, p) for a, p in zip(actor, agent.actor.parameters(), strict=True)
        )
        assert moved == (n % 2 == 0) == ("actor_loss" in metrics), n
        assert torch.equal(log_alpha, agent.temperature.log_alpha) == (n % 2 == 1), n
        assert not torch.equal(critic, agent.critic.layers[0].weight)
        assert not torch.equal(target, agent.critic_target.layers[0].weight)


def test_gae_by_hand():
    """GAE(λ) on a 3-step rollout with an episode end after step 1 (γ = 0.5, λ = 0.5)."""
    ro = RolloutBuffer(n_steps=3, num_envs=1, obs_dim=1, act_dim=1)
    for r, v, d in [(1.0, 0.5, 0.0), (2.0, 1.0, 1.0), (3.0, 2.0, 0.0)]:
        ro.add(rewards=torch.tensor([r]), values=torch.tensor([v]), dones=torch.tensor([d]))
    adv, ret = ro.advantages(torch.tensor([4.0]), gamma=0.5, lam=0.5)
    d2 = 3.0 + 0.5 * 4.0 - 2.0  # last step bootstraps the value after the rollout
    d1 = 2.0 - 1.0  # episode ended: no bootstrap
    d0 = 1.0 + 0.5 * 1.0 - 0.5
    np.testing.assert_allclose(adv[:, 0], [d0 + 0.25 * d1, d1, d2])
    np.testing.assert_allclose(ret[:, 0], adv[:, 0] + torch.tensor([0.5, 1.0, 2.0]))


@pytest.mark.parametrize("mode", MODES)
def test_ppo_bootstraps_truncation_and_masks_reset_steps(mode, make_vec):
    """Truncated steps get r + γ V(s_final); terminated steps keep r; NEXT_STEP reset steps
    are marked invalid. CounterEnv: reward 1, episodes of 3 steps, even ones terminate."""
    envs = make_vec(lambda: CounterEnv(length=3), n=1, mode=mode)
    n_steps = 8 if mode is AutoresetMode.NEXT_STEP else 6
    agent = build("ppo", envs, n_steps=100, normalize_obs=False, normalize_reward=False, gamma=0.5)
    agent.learn(envs, n_steps)
    ro = agent.rollout
    valid = ro.valid[: ro.t, 0]
    rewards = ro.rewards[: ro.t, 0][valid]
    obs = ro.obs[: ro.t, 0][valid]
    assert obs.tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
    with torch.no_grad():
        v_final = agent.model.value(torch.tensor([[1.0, 3.0]]))
    np.testing.assert_allclose(rewards[:5], [1.0] * 5)
    np.testing.assert_allclose(rewards[5], 1.0 + 0.5 * v_final, rtol=1e-6)
    assert ro.dones[: ro.t, 0][valid].tolist() == [0, 0, 1, 0, 0, 1]
    assert int((~valid).sum()) == (2 if mode is AutoresetMode.NEXT_STEP else 0)


def test_ppo_anneal_lr_decays_linearly_from_each_rollouts_start(make_vec):
    """With anneal_lr each update steps at lr · (1 − rollout start / total_steps)."""
    envs = make_vec(lambda: CounterEnv(length=3), n=2)
    agent = build(
        "ppo", envs, n_steps=5, batch_size=10, n_epochs=3, learning_rate=1e-3, anneal_lr=True
    )
    used: list[float] = []
    step = agent.optim.step

    def recording_step(*args, **kwargs):
        used.append(agent.optim.param_groups[0]["lr"])
        return step(*args, **kwargs)

    agent.optim.step = recording_step
    agent.learn(envs, 40)  # 4 rollouts of 5 steps x 2 envs, one minibatch x 3 epochs each
    expected = [1e-3 * (1 - start / 40) for start in (0, 10, 20, 30) for _ in range(3)]
    np.testing.assert_allclose(used, expected)


@pytest.mark.parametrize(("target_kl", "steps"), [(None, 3 * 3), (1e-6, 1)])
def test_ppo_target_kl_ends_the_update_at_the_first_minibatch_past_it(make_vec, target_kl, steps):
    """target_kl: the first minibatch (ρ = 1, KL estimate 0) steps; the second, past
    1.5 × 1e-6, takes no step and ends the update, epochs and all. None: every minibatch of
    every epoch steps (40 rows less the 10 reset rows: 3 minibatches, 3 epochs)."""
    envs = make_vec(lambda: CounterEnv(length=3), n=2)
    agent = build("ppo", envs, n_steps=20, batch_size=8, n_epochs=3, target_kl=target_kl)
    agent.learn(envs, 40)
    assert int(agent.optim.state_dict()["state"][0]["step"]) == steps
