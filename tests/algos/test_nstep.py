"""n-step returns: the window's arithmetic, what the agents store, and the one-step default."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode
from test_api import build

from lab.algos.nstep import NStepWindow
from tests.algos.conftest import CounterEnv

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]


class RewardIsStepEnv(CounterEnv):
    """CounterEnv paying the step index it arrives at (1, 2, 3, ...), so returns are checkable."""

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float(self.t), terminated, truncated, info


def one_env_step(window: NStepWindow, t: int, reward: float, terminated=False, truncated=False):
    obs = torch.tensor([[float(t)]])
    return window.add(
        np.array([True]), obs, obs.clone(), np.array([reward]),
        np.array([[t + 1.0]], np.float32), np.array([terminated]), np.array([truncated]),
    )  # fmt: skip


def test_window_emits_n_step_returns_then_flushes_at_the_episode_end():
    """n = 3, γ = 0.5, rewards 1..5, terminated at the fifth step: two full 3-step
    transitions, then the flush of the last three with 3, 2 and 1 steps."""
    window = NStepWindow(3, 0.5, num_envs=1)
    out = [one_env_step(window, t, t + 1.0, terminated=t == 4) for t in range(5)]
    assert out[0] is None and out[1] is None
    obs, _, ret, nxt, term, disc = out[2]
    assert obs.tolist() == [[0.0]] and nxt.tolist() == [[3.0]]
    assert ret.tolist() == [1 + 0.5 * 2 + 0.25 * 3] and disc.tolist() == [0.125]
    assert term.tolist() == [0.0]
    assert out[3][2].tolist() == [2 + 0.5 * 3 + 0.25 * 4]
    obs, _, ret, nxt, term, disc = out[4]
    assert obs.flatten().tolist() == [2.0, 3.0, 4.0]
    assert nxt.flatten().tolist() == [5.0, 5.0, 5.0]
    assert ret.tolist() == [3 + 0.5 * 4 + 0.25 * 5, 4 + 0.5 * 5, 5.0]
    assert disc.tolist() == [0.125, 0.25, 0.5] and term.tolist() == [1.0, 1.0, 1.0]
    assert window.pending == [[]]


def test_the_window_keeps_copies_of_arrays_the_env_reuses():
    """A vector env may write the next step into the same arrays: pending entries must not
    change with them."""
    window = NStepWindow(2, 0.5, num_envs=1)
    obs, nxt = torch.zeros(1, 1), np.zeros((1, 1), np.float32)
    flags = np.array([False])
    window.add(np.array([True]), obs, obs, np.array([1.0]), nxt, flags, flags)
    obs += 1.0
    nxt += 1.0
    emitted = window.add(np.array([True]), obs, obs, np.array([1.0]), nxt, flags, flags)
    assert emitted[0].tolist() == [[0.0]]


def test_truncation_flushes_without_terminal_flag_and_clear_forgets():
    window = NStepWindow(4, 0.9, num_envs=1)
    one_env_step(window, 0, 1.0)
    _, _, ret, _, term, disc = one_env_step(window, 1, 1.0, truncated=True)
    assert ret.tolist() == pytest.approx([1.9, 1.0]) and term.tolist() == [0.0, 0.0]
    assert disc.tolist() == pytest.approx([0.81, 0.9])
    one_env_step(window, 0, 1.0)
    window.clear()
    assert window.pending == [[]]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["ddpg", "td3", "sac"])
def test_agents_store_n_step_transitions_in_both_autoreset_modes(name, mode, make_vec):
    """Episodes of 3 steps (rewards 1, 2, 3), n = 2, γ = 0.5: per episode (s0, R = 1 + 0.5·2,
    s2, γ²), then at the end (s1, 2 + 0.5·3, s3, γ²) and (s2, 3, s3, γ) with the episode's
    terminal flag; reset steps never enter; two envs interleave."""
    envs = make_vec(lambda: RewardIsStepEnv(length=3), n=2, mode=mode)
    agent = build(name, envs, learning_starts=10_000, n_step=2, gamma=0.5)
    agent.learn(envs, 2 * (12 if mode is AutoresetMode.NEXT_STEP else 9))
    b = agent.buffer
    got = [
        (tuple(b.obs[i].tolist()), float(b.rewards[i]), tuple(b.next_obs[i].tolist()),
         float(b.discount[i]), float(b.terminated[i]))
        for i in range(len(b))
    ]  # fmt: skip
    expected = []
    for ep in range(3):
        term = float(ep % 2 == 0)
        expected.append([((ep, 0), 2.0, (ep, 2), 0.25, 0.0)])
        expected.append([((ep, 1), 3.5, (ep, 3), 0.25, term), ((ep, 2), 3.0, (ep, 3), 0.5, term)])
    # Both envs emit at the same steps: per emitting step, env 0's transitions then env 1's.
    interleaved = [t for group in expected for t in group + group]
    assert got == interleaved


def test_one_step_agents_store_gamma_as_the_discount(make_vec):
    envs = make_vec(lambda: CounterEnv(length=3))
    agent = build("sac", envs, learning_starts=10_000, gamma=0.9)
    agent.learn(envs, 12)
    assert agent.nstep is None
    assert torch.equal(agent.buffer.discount[: len(agent.buffer)], torch.full((9,), 0.9))


def test_n_step_must_be_at_least_one(make_vec):
    with pytest.raises(ValueError, match="n_step"):
        NStepWindow(0, 0.99, 1)
