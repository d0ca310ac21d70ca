"""FusedAdam without the private ``torch._fused_adam_``: the public ``Adam(fused=True)`` path,
forced by taking the op away from lab.algos.optim or changing its signature, trains to the very
same numbers. (The op stays in torch itself: the public Adam(fused=True) of this torch calls it.)"""

from __future__ import annotations

import pytest
import torch
from torch import nn

from lab.algos import make_agent
from lab.algos import optim as optim_module
from lab.algos.optim import FusedAdam, direct_step_available
from tests.algos.conftest import FAST


@pytest.fixture
def probe():
    """A fresh probe of the private op before and after the test."""
    direct_step_available.cache_clear()
    yield direct_step_available
    direct_step_available.cache_clear()


def _no_fused_adam(monkeypatch) -> None:
    monkeypatch.setattr(optim_module, "_private_fused_adam", None)


def _other_signature(monkeypatch) -> None:
    def fused_adam_(params, grads, exp_avgs, exp_avg_sqs, steps, *, lr):  # an older layout
        raise AssertionError("must not be called with the wrong signature")

    monkeypatch.setattr(optim_module, "_private_fused_adam", fused_adam_)


def _other_result(monkeypatch) -> None:
    monkeypatch.setattr(optim_module, "_private_fused_adam", lambda *args, **kwargs: None)


@pytest.mark.parametrize("break_op", [_no_fused_adam, _other_signature, _other_result])
def test_a_missing_or_changed_op_is_detected(monkeypatch, probe, break_op) -> None:
    break_op(monkeypatch)
    assert probe() is False
    net = nn.Linear(3, 2)
    opt = FusedAdam(net.parameters(), lr=1e-3)
    assert opt.direct is False
    for _ in range(3):  # steps through Adam.step() only, never the broken op
        net(torch.ones(4, 3)).sum().backward()
        opt.step()
        opt.zero_grad()


def _train(name: str, pendulum) -> dict[str, torch.Tensor]:
    envs = pendulum(2)
    agent = make_agent(
        name, envs.single_observation_space, envs.single_action_space, num_envs=2, seed=5,
        **FAST[name],
    )  # fmt: skip
    agent.learn(envs, 300)
    return {k: v.clone() for k, v in agent.actor.state_dict().items()}


@pytest.mark.parametrize("name", ["sac", "td3"])
def test_the_fallback_trains_bit_for_bit_like_the_direct_path(monkeypatch, probe, name, pendulum):
    direct = _train(name, pendulum)  # the direct path where this torch's op works
    _no_fused_adam(monkeypatch)
    probe.cache_clear()
    fallback = _train(name, pendulum)
    assert direct.keys() == fallback.keys()
    for key in direct:
        torch.testing.assert_close(fallback[key], direct[key], rtol=0, atol=0)


def test_direct_false_forces_the_public_path(probe) -> None:
    assert FusedAdam(nn.Linear(2, 2).parameters(), lr=1e-3, direct=False).direct is False
    assert optim_module.FusedAdam is FusedAdam
