"""SeedGroup: S seeds in one batched learner are S stand-alone agents, to rounding."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lab.algos import make_agent
from lab.algos.buffers import Batch
from lab.algos.seed_group import NonFiniteLoss, SeedGroup
from tests.algos.conftest import FAST, IdentityEnv

OFF_POLICY = ["ddpg", "td3", "sac"]
SEEDS = [3, 4, 5]
OBS = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = spaces.Box(-2.0, 2.0, (2,), np.float32)


def flat_state(agent) -> dict[str, torch.Tensor]:
    """Every tensor of an agent's checkpoint (networks, targets, optimiser moments, rng)."""
    return flat_state_of(agent.state_dict())


def flat_state_of(state: dict) -> dict[str, torch.Tensor]:
    out: dict[str, torch.Tensor] = {}

    def walk(prefix, obj):
        if isinstance(obj, torch.Tensor):
            out[prefix] = obj.double() if obj.is_floating_point() else obj
        elif isinstance(obj, dict):
            for k, v in obj.items():
                walk(f"{prefix}.{k}", v)

    walk("", state)
    return out


def assert_same_state(a, b, atol=1e-5):
    sa, sb = flat_state(a), flat_state(b)
    assert sa.keys() == sb.keys()
    for key in sa:
        if sa[key].is_floating_point():
            torch.testing.assert_close(sa[key], sb[key], atol=atol, rtol=0, msg=key)
        else:
            assert torch.equal(sa[key], sb[key]), key


def random_batch(gen: torch.Generator, b: int = 32) -> Batch:
    return Batch(
        torch.randn(b, 3, generator=gen),
        torch.rand(b, 2, generator=gen) * 2 - 1,
        torch.randn(b, generator=gen),
        torch.randn(b, 3, generator=gen),
        (torch.rand(b, generator=gen) < 0.2).float(),
        torch.full((b,), 0.99),
    )


@pytest.mark.parametrize("name", OFF_POLICY)
def test_batched_update_equals_unbatched_updates(name):
    """From the same weights and minibatches, each batched update of S seeds gives every seed
    what its own update gives alone: weights, targets, Adam moments, metrics, RNG (1e-5)."""
    group = SeedGroup(name, OBS, ACT, seeds=SEEDS, **FAST[name])
    alone = [make_agent(name, OBS, ACT, seed=s, **FAST[name]) for s in SEEDS]
    for k, agent in enumerate(alone):
        assert_same_state(group.member(k), agent, atol=0)  # the same start
    gen = torch.Generator().manual_seed(0)
    for _ in range(4):  # TD3: both sides of the policy delay; Adam past its first step
        batches = [random_batch(gen) for _ in SEEDS]
        out = group.core._update(Batch(*(torch.stack(f) for f in zip(*batches, strict=True))))
        group.core.num_updates += 1
        group._dirty = [True] * len(SEEDS)
        for k, agent in enumerate(alone):
            ref = agent._update(batches[k])
            agent.num_updates += 1
            assert out.keys() == ref.keys()
            for key in ref:
                torch.testing.assert_close(out[key][k], ref[key], atol=1e-5, rtol=0)
    for k, agent in enumerate(alone):
        assert_same_state(group.member(k), agent)


@pytest.mark.parametrize("name", OFF_POLICY)
def test_batched_learn_sees_the_same_episodes_as_alone(name, make_vec):
    """learn(): warm-up, exploration, storage and updates of seed k in the group follow seed k
    alone — the same observations and rewards step by step, the same final state (1e-4)."""
    total = 160  # 64 warm-up steps, then updates
    seen_group: list[list[np.ndarray]] = [[] for _ in SEEDS]

    def recorder(log):
        return lambda ls: log.append(np.concatenate([ls.obs.ravel(), ls.rewards]))

    envs = [make_vec(lambda: IdentityEnv(dim=2), n=2) for _ in SEEDS]
    space = envs[0]
    group = SeedGroup(name, space.single_observation_space, space.single_action_space,
                      seeds=SEEDS, num_envs=2, **FAST[name])  # fmt: skip
    group.learn(envs, total, [recorder(log) for log in seen_group])
    for k, seed in enumerate(SEEDS):
        env = make_vec(lambda: IdentityEnv(dim=2), n=2)
        agent = make_agent(name, env.single_observation_space, env.single_action_space,
                           num_envs=2, seed=seed, **FAST[name])  # fmt: skip
        seen: list[np.ndarray] = []
        agent.learn(env, total, recorder(seen))
        np.testing.assert_allclose(np.stack(seen_group[k]), np.stack(seen), atol=1e-4)
        assert group.member(k).num_steps == agent.num_steps == total
        assert group.member(k).num_updates == agent.num_updates > 0
        assert_same_state(group.member(k), agent, atol=1e-4)


@pytest.mark.parametrize("name", OFF_POLICY)
def test_a_nan_seed_fails_alone_and_leaves_the_others_untouched(name, make_vec):
    """A NaN loss in seed 1 stops seed 1 with the reason; seeds 0 and 2 end bit for bit where
    they end in a group whose seed 1 is healthy."""

    def run(poison: bool) -> SeedGroup:
        envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
        group = SeedGroup(name, envs[0].single_observation_space,
                          envs[0].single_action_space, seeds=SEEDS, **FAST[name])  # fmt: skip
        group.learn(envs, 100)
        if poison:
            group.members[1].buffer.rewards[:] = float("nan")
        group.learn(envs, 180)
        return group

    healthy, poisoned = run(False), run(True)
    assert healthy.failures == {} and all(healthy.running)
    failure = poisoned.failures[1]
    assert isinstance(failure, NonFiniteLoss) and "nan" in str(failure)
    assert failure.step == 101  # the first update after the poisoning
    assert poisoned.running == [True, False, True]
    assert poisoned.members[1].num_steps == 101
    for k in (0, 2):
        assert_same_state(poisoned.member(k), healthy.member(k), atol=0)


def test_a_failing_callback_stops_only_its_seed(make_vec):
    envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
    group = SeedGroup("td3", envs[0].single_observation_space, envs[0].single_action_space,
                      seeds=SEEDS, **FAST["td3"])  # fmt: skip

    def broken(ls):
        if ls.step == 50:
            raise OSError("disk full")

    at_stop = {}

    def stops_at_90(ls):
        if ls.step == 90:
            at_stop["state"] = group.member(2).state_dict()
            return False
        return True

    group.learn(envs, 120, [None, broken, stops_at_90])
    assert isinstance(group.failures[1], OSError)
    assert [m.num_steps for m in group.members] == [120, 50, 90]
    assert group.running == [True, False, False]
    # the stopped seed's slot kept computing in the batched updates; its agent did not change
    stopped = flat_state(group.member(2))
    for key, value in flat_state_of(at_stop["state"]).items():
        assert torch.equal(stopped[key], value), key


@pytest.mark.parametrize("name", OFF_POLICY)
def test_a_member_checkpoint_resumes_alone_and_in_a_group(name, make_vec):
    """A seed's checkpoint taken from the group is an ordinary agent checkpoint: a stand-alone
    agent resumed from it and a group resumed from its seeds' checkpoints continue alike."""
    envs = [make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS]
    group = SeedGroup(name, envs[0].single_observation_space, envs[0].single_action_space,
                      seeds=SEEDS, **FAST[name])  # fmt: skip
    group.learn(envs, 100)
    states = []
    for k in range(len(SEEDS)):
        buf = io.BytesIO()
        torch.save(group.member(k).state_dict(include_buffer=True), buf)
        buf.seek(0)
        states.append(torch.load(buf, weights_only=True))

    resumed = SeedGroup(name, envs[0].single_observation_space, envs[0].single_action_space,
                        seeds=SEEDS, **FAST[name])  # fmt: skip
    for member, state in zip(resumed.members, states, strict=True):
        member.load_state_dict(state)
    resumed.stack()
    resumed.learn([make_vec(lambda: IdentityEnv(dim=2)) for _ in SEEDS], 200)

    alone = make_agent(name, envs[0].single_observation_space, envs[0].single_action_space,
                       seed=SEEDS[1], **FAST[name])  # fmt: skip
    alone.load_state_dict(states[1])
    alone.learn(make_vec(lambda: IdentityEnv(dim=2)), 200)
    assert alone.num_steps == resumed.member(1).num_steps == 200
    assert_same_state(resumed.member(1), alone, atol=1e-4)


def test_bad_arguments_are_refused():
    with pytest.raises(
        ValueError, match=r"algorithm: SeedGroup trains ddpg, sac, td3 \(PPO: PPOSeedGroup\)"
    ):
        SeedGroup("ppo", OBS, ACT, seeds=[0, 1])
    with pytest.raises(ValueError, match="seeds: must be distinct"):
        SeedGroup("sac", OBS, ACT, seeds=[0, 0])
    group = SeedGroup("sac", OBS, ACT, seeds=[0, 1], **FAST["sac"])
    with pytest.raises(ValueError, match=r"envs: one vector env per seed \(2\), got 1"):
        group.learn([None], 10)
