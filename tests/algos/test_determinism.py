"""Seeded determinism and bit-exact save → load → continue, for every algorithm."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from test_api import build

from tests.algos.conftest import ALGOS


def assert_state_equal(a, b, path="state"):
    """Recursive exact equality of two state trees (tensors compared bit for bit)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), path
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            assert_state_equal(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_state_equal(x, y, f"{path}[{i}]")
    else:
        assert a == b, path


def record(agent, envs, total, extra=None):
    """Run ``learn`` and collect (actions, metrics) per step."""
    log = []

    def callback(step):
        log.append((step.actions.copy(), dict(step.metrics)))
        if extra is not None:
            extra(step)

    agent.learn(envs, total, callback)
    return log


@pytest.mark.parametrize("name", ALGOS)
def test_same_seed_same_run_different_seed_different_run(name, pendulum):
    runs = [record(build(name, pendulum(2), seed=s), pendulum(2), 300) for s in (3, 3, 4)]
    a, b, c = runs
    assert len(a) == len(b)
    for (act_a, m_a), (act_b, m_b) in zip(a, b, strict=True):
        np.testing.assert_array_equal(act_a, act_b)
        assert m_a == m_b
    assert any(m for _, m in a)
    assert not all(np.array_equal(x, y) for (x, _), (y, _) in zip(a, c, strict=True))


CASES = (
    [(name, {}) for name in ALGOS]
    + [(n, {"bf16": True}) for n in ("ddpg", "td3", "sac")]
    + [(n, {"n_step": 3}) for n in ("td3", "sac")]
    + [("ppo", {"anneal_lr": True})]
)


@pytest.mark.parametrize(
    ("name", "extra"), CASES, ids=lambda c: c if isinstance(c, str) else str(c)
)
def test_save_load_continue_equals_uninterrupted(name, extra, pendulum):
    """Checkpoint mid-learn (PPO: mid-rollout), load into a fresh agent, continue on the same
    envs: final weights, optimiser state, RNG and buffer equal an uninterrupted run's (also
    with bf16 updates, whose working copies are rebuilt from the float32 weights on load, and
    with n-step returns, whose pending window is part of the checkpoint)."""
    total, cut = 240, 130
    straight = build(name, pendulum(2), seed=7, **extra)
    straight_log = record(straight, pendulum(2), total)

    first, envs = build(name, pendulum(2), seed=7, **extra), pendulum(2)
    saved = {}

    def stop_at_cut(step):
        if step.step >= cut:
            buf = io.BytesIO()
            torch.save(first.state_dict(include_buffer=True), buf)
            saved["bytes"] = buf.getvalue()
            return False
        return True

    first.learn(envs, total, stop_at_cut)
    resumed = build(name, pendulum(2), seed=99, **extra)  # another seed: all from the file
    resumed.load_state_dict(torch.load(io.BytesIO(saved["bytes"]), weights_only=True))
    log = []
    resumed.learn(
        envs, total, lambda s: log.append((s.actions.copy(), dict(s.metrics))), reset=False
    )
    resumed_log = log

    assert resumed.num_steps == straight.num_steps
    assert_state_equal(
        resumed.state_dict(include_buffer=True), straight.state_dict(include_buffer=True)
    )
    tail = straight_log[len(straight_log) - len(resumed_log) :]
    for (act_a, m_a), (act_b, m_b) in zip(tail, resumed_log, strict=True):
        np.testing.assert_array_equal(act_a, act_b)
        assert m_a == m_b


@pytest.mark.parametrize("name", ALGOS)
def test_callback_may_inspect_the_agent_without_changing_training(name, pendulum):
    """Evaluation and checkpointing from the callback leave the run bit-identical."""
    plain = build(name, pendulum(1), seed=1)
    plain_log = record(plain, pendulum(1), 200)
    probed = build(name, pendulum(1), seed=1)
    probe_obs = np.zeros((4, 3), np.float32)

    def probe(step):
        probed.act(probe_obs, deterministic=True)
        probed.policy().act(probe_obs)
        probed.state_dict()

    probed_log = record(probed, pendulum(1), 200, extra=probe)
    for (act_a, m_a), (act_b, m_b) in zip(plain_log, probed_log, strict=True):
        np.testing.assert_array_equal(act_a, act_b)
        assert m_a == m_b


def test_learn_again_on_the_same_envs_continues(pendulum):
    """Two learn calls on the same envs equal one call (no reset in between)."""
    one, two = build("sac", pendulum(1), seed=2), build("sac", pendulum(1), seed=2)
    envs_one, envs_two = pendulum(1), pendulum(1)
    one.learn(envs_one, 200)
    two.learn(envs_two, 90)
    two.learn(envs_two, 200)
    assert_state_equal(one.state_dict(include_buffer=True), two.state_dict(include_buffer=True))


def test_reset_false_without_a_checkpoint_raises(pendulum):
    with pytest.raises(ValueError, match="no saved observation"):
        build("td3", pendulum(1)).learn(pendulum(1), 10, reset=False)


@pytest.mark.parametrize("name", ["generalist", "cluttered", "escape"])
def test_deterministic_action_does_not_depend_on_the_batch(name):
    """A shipped policy gives each observation the same action bits alone, in a batch of 2-3
    (torch's small-batch GEMM kernels sum in another order) and in a batch of 64, so lab
    render's single env replays lab eval's batched episodes exactly."""
    from lab.server import load_policy
    from lab.server.policies import shipped_policy

    policy = load_policy(shipped_policy(name).path)
    dim = int(np.prod(policy.metadata["obs_shape"]))
    obs = np.random.default_rng(0).uniform(0.0, 1.0, (64, dim)).astype(np.float32)
    batched = policy.act(obs)
    for n in (1, 2, 3, 5):
        np.testing.assert_array_equal(policy.act(obs[:n]), batched[:n])
    np.testing.assert_array_equal(policy.act(obs[7]), batched[7])
