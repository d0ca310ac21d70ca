"""PPOSeedGroup: S PPO seeds in one batched learner are S stand-alone agents, to rounding,
with per-seed KL early stopping."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lab.algos import make_agent, make_seed_group
from lab.algos.ppo import gaussian_log_prob
from lab.algos.ppo_seeds import PPOSeedGroup
from lab.algos.seed_group import NonFiniteLoss
from tests.algos.conftest import FAST, IdentityEnv
from tests.algos.test_seed_group import assert_same_state, flat_state, flat_state_of

SEEDS = [3, 4, 5]
OBS = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = spaces.Box(-2.0, 2.0, (2,), np.float32)
# 2 envs x 16 steps: 32 rows less the reset rows, minibatches of 8 (as many a seed as fit)
UPDATE = {"hidden": (16, 16), "n_steps": 16, "batch_size": 8, "n_epochs": 4,
          "learning_rate": 1e-2, "target_kl": 0.02}  # fmt: skip


def fill_rollout(agents, gen: torch.Generator, k: int) -> int:
    """A random rollout, the same in every agent of ``agents``: seed k's reset rows and the
    spread of its behaviour policy's log-probabilities differ from the other seeds', so its
    KL estimate crosses target_kl at its own minibatch. Returns its minibatches per epoch."""
    ro = agents[0].rollout
    shape = ro.rewards.shape
    obs = torch.randn(*shape, 3, generator=gen)
    actions = torch.randn(*shape, 2, generator=gen)
    with torch.no_grad():
        mean, log_std = agents[0].model.distribution(obs)
        log_probs = gaussian_log_prob(actions, mean, log_std)
    log_probs = log_probs + (0.12 * k) * torch.randn(shape, generator=gen)
    fields = {
        "obs": obs,
        "actions": actions,
        "log_probs": log_probs,
        "values": torch.randn(shape, generator=gen),
        "rewards": torch.randn(shape, generator=gen) * (1 + k),
        "dones": (torch.rand(shape, generator=gen) < 0.1).float(),
        "valid": torch.rand(shape, generator=gen) > 0.1 + 0.15 * k,
    }
    for agent in agents:
        for key, value in fields.items():
            getattr(agent.rollout, key)[:] = value
        agent.rollout.t = agent.rollout.n_steps
    return max(1, int(fields["valid"].sum()) // agents[0].cfg.batch_size)


@pytest.mark.parametrize("target_kl", [0.02, None])
def test_batched_update_equals_unbatched_updates_with_per_seed_kl_stops(target_kl):
    """From the same weights and rollouts, each batched update of S seeds gives every seed
    what its own update gives alone — weights, Adam moments and step counts, metrics, RNG (to
    1e-5) — while the seeds stop on target_kl at different epochs (None: none stops)."""
    hp = {**UPDATE, "target_kl": target_kl}
    group = PPOSeedGroup(OBS, ACT, seeds=SEEDS, num_envs=2, **hp)
    alone = [make_agent("ppo", OBS, ACT, num_envs=2, seed=s, **hp) for s in SEEDS]
    for k, agent in enumerate(alone):
        assert_same_state(group.member(k), agent, atol=0)  # the same start
    gen = torch.Generator().manual_seed(0)
    stop_epochs = []  # per update, the epoch each seed stopped in (n_epochs: it did not)
    for _ in range(3):  # Adam past its first step, from per-seed step counts that differ
        sizes = [fill_rollout([group.members[k], alone[k]], gen, k) for k in range(len(SEEDS))]
        last_value = torch.randn(len(SEEDS), 2, generator=gen)
        out = group._update(list(range(len(SEEDS))), last_value)
        before = [_adam_steps(a) for a in alone]
        for k, agent in enumerate(alone):
            ref = agent._update(last_value[k])
            assert out[k].keys() == ref.keys()
            for key in ref:
                assert out[k][key] == pytest.approx(ref[key], abs=1e-5, rel=0), key
        steps = [_adam_steps(a) - b for a, b in zip(alone, before, strict=True)]
        stop_epochs.append([n // size for n, size in zip(steps, sizes, strict=True)])
        for k, agent in enumerate(alone):
            assert_same_state(group.member(k), agent)
    if target_kl is None:
        assert all(epochs == [UPDATE["n_epochs"]] * len(SEEDS) for epochs in stop_epochs)
    else:
        assert any(len(set(epochs)) > 1 and min(epochs) < UPDATE["n_epochs"]
                   for epochs in stop_epochs), stop_epochs  # fmt: skip


def _adam_steps(agent) -> int:
    state = agent.optim.state_dict()["state"]
    return int(state[0]["step"]) if state else 0


# FAST's PPO with early stopping that triggers and a step size that anneals
LEARN = {**FAST["ppo"], "target_kl": 0.005, "anneal_lr": True, "learning_rate": 3e-3}


def new_group(envs, **kw) -> PPOSeedGroup:
    group = make_seed_group("ppo", envs[0].single_observation_space,
                            envs[0].single_action_space, seeds=SEEDS,
                            num_envs=envs[0].num_envs, **{**LEARN, **kw})  # fmt: skip
    assert isinstance(group, PPOSeedGroup)
    return group


def test_batched_learn_sees_the_same_episodes_as_alone(make_vec):
    """learn(): rollouts (normalised observations and rewards, time-limit bootstraps, reset
    rows), updates and early stops of seed k in the group follow seed k alone — the same
    observations and rewards step by step, the same metrics, the same final state (1e-4)."""
    total = 3 * 64 * 2  # three rollouts of 64 steps of 2 envs; episodes of 10 steps
    seen_group: list[list[np.ndarray]] = [[] for _ in SEEDS]
    metrics_group: list[list[dict]] = [[] for _ in SEEDS]

    def recorder(log, metrics):
        def record(ls):
            log.append(np.concatenate([ls.obs.ravel(), ls.rewards]))
            if ls.metrics:
                metrics.append(ls.metrics)

        return record

    envs = [make_vec(lambda: IdentityEnv(dim=2), n=2) for _ in SEEDS]
    group = new_group(envs)
    group.learn(
        envs, total, [recorder(*logs) for logs in zip(seen_group, metrics_group, strict=True)]
    )
    for k, seed in enumerate(SEEDS):
        env = make_vec(lambda: IdentityEnv(dim=2), n=2)
        agent = make_agent("ppo", env.single_observation_space, env.single_action_space,
                           num_envs=2, seed=seed, **LEARN)  # fmt: skip
        seen: list[np.ndarray] = []
        metrics: list[dict] = []
        agent.learn(env, total, recorder(seen, metrics))
        np.testing.assert_allclose(np.stack(seen_group[k]), np.stack(seen), atol=1e-4)
        assert len(metrics_group[k]) == len(metrics) == 3
        for got, want in zip(metrics_group[k], metrics, strict=True):
            assert got == pytest.approx(want, abs=1e-4)
        assert group.member(k).num_steps == agent.num_steps == total
        assert_same_state(group.member(k), agent, atol=1e-4)
    # early stopping cut some updates short: fewer Adam steps than 3 full updates
    assert min(_adam_steps(group.member(k)) for k in range(len(SEEDS))) < 3 * 2 * 3


def test_a_nan_seed_fails_alone_and_leaves_the_others_untouched(make_vec):
    """A NaN loss in seed 1 stops seed 1 with the reason; seeds 0 and 2 end bit for bit where
    they end in a group whose seed 1 is healthy after that update, and to rounding (the
    minibatches' padding follows the seeds still in) when they train on."""

    def run(poison: bool, total: int) -> PPOSeedGroup:
        envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
        group = new_group(envs)
        group.learn(envs, 100)
        if poison:  # the reward scale of seed 1: its scaled rewards, advantages, losses NaN
            group.members[1].ret_rms.var = torch.tensor(float("nan"), dtype=torch.float64)
        group.learn(envs, total)
        return group

    healthy, poisoned = run(False, 128), run(True, 128)
    assert healthy.failures == {} and all(healthy.running)
    failure = poisoned.failures[1]
    assert isinstance(failure, NonFiniteLoss) and "nan" in str(failure)
    assert failure.step == 128  # the update at the end of the poisoned rollout
    assert poisoned.running == [True, False, True]
    for k in (0, 2):
        assert_same_state(poisoned.member(k), healthy.member(k), atol=0)
    healthy, poisoned = run(False, 320), run(True, 320)
    assert poisoned.members[1].num_steps == 128
    for k in (0, 2):
        assert poisoned.member(k).num_steps == 320
        assert_same_state(poisoned.member(k), healthy.member(k), atol=1e-5)


def test_a_member_checkpoint_resumes_alone_and_in_a_group(make_vec):
    """A seed's checkpoint taken from the group mid-rollout is an ordinary PPO checkpoint: a
    stand-alone agent resumed from it and a group resumed from its seeds' checkpoints
    continue alike."""
    envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
    group = new_group(envs)
    group.learn(envs, 100)  # one update behind, 36 steps into the next rollout
    states = []
    for k in range(len(SEEDS)):
        buf = io.BytesIO()
        torch.save(group.member(k).state_dict(), buf)
        buf.seek(0)
        states.append(torch.load(buf, weights_only=True))

    resumed = new_group(envs)
    for member, state in zip(resumed.members, states, strict=True):
        member.load_state_dict(state)
    resumed.stack()
    resumed.learn([make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS], 200)

    alone = make_agent("ppo", envs[0].single_observation_space, envs[0].single_action_space,
                       seed=SEEDS[1], **LEARN)  # fmt: skip
    alone.load_state_dict(states[1])
    alone.learn(make_vec(lambda: IdentityEnv(dim=2)), 200)
    assert alone.num_steps == resumed.member(1).num_steps == 200
    assert_same_state(resumed.member(1), alone, atol=1e-4)


def test_stack_and_member_carry_each_seeds_own_state(make_vec):
    """stack() then member(k) gives back every seed's state as loaded, including a seed whose
    optimiser has not stepped yet (no Adam state, as a fresh agent) beside seeds that have."""
    envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
    trained = new_group(envs)
    trained.learn(envs, 100)
    states = [trained.member(k).state_dict() for k in range(len(SEEDS))]
    group = new_group(envs)
    fresh = group.members[1].state_dict()
    for k in (0, 2):
        group.members[k].load_state_dict(states[k])
    group.stack()
    group._dirty = [True] * len(SEEDS)  # copy everything back out of the group
    assert group.member(1).optim.state_dict()["state"] == {}
    for k, want in zip(range(len(SEEDS)), [states[0], fresh, states[2]], strict=True):
        got = flat_state(group.member(k))
        assert got.keys() == flat_state_of(want).keys()
        for key, value in flat_state_of(want).items():
            assert torch.equal(got[key], value), (k, key)


def test_a_stopped_seed_stays_as_it_stopped(make_vec):
    envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
    group = new_group(envs)
    at_stop = {}

    def stops_at_90(ls):
        if ls.step == 90:
            at_stop["state"] = group.member(2).state_dict()
            return False
        return True

    group.learn(envs, 200, [None, None, stops_at_90])
    assert [m.num_steps for m in group.members] == [200, 200, 90]
    stopped = flat_state(group.member(2))
    for key, value in flat_state_of(at_stop["state"]).items():
        assert torch.equal(stopped[key], value), key


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="seeds: must be distinct"):
        PPOSeedGroup(OBS, ACT, seeds=[0, 0])
    with pytest.raises(ValueError, match="model: a PPOSeedGroup builds"):
        PPOSeedGroup(OBS, ACT, seeds=[0, 1], model=torch.nn.Linear(1, 1))
    group = PPOSeedGroup(OBS, ACT, seeds=[0, 1], **FAST["ppo"])
    with pytest.raises(ValueError, match=r"envs: one vector env per seed \(2\), got 1"):
        group.learn([None], 10)
