"""bf16 updates (lab.algos.precision): one switch per agent, working copies that follow their
float32 masters through any in-place change, gradients that reach the masters through autograd
(so any optimiser works), and an optimiser whose step hooks run."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn
from torch.optim.optimizer import register_optimizer_step_post_hook

from lab.algos import make_agent
from lab.algos.base import frozen, soft_update, target_copy
from lab.algos.networks import mlp
from lab.algos.optim import FusedAdam
from lab.algos.precision import Bf16Layer, UpdatePrecision, float32_copy

BF16 = torch.bfloat16


def prepared_mlp(seed: int = 0) -> tuple[nn.Sequential, UpdatePrecision]:
    torch.manual_seed(seed)
    net = mlp(3, 2, (8, 8))
    precision = UpdatePrecision(bf16=True)
    precision.prepare(net)
    return net, precision


def bf16_layers(net: nn.Module) -> list[Bf16Layer]:
    return [m for m in net.modules() if isinstance(m, Bf16Layer) and m.working is not None]


def assert_copies_are_masters_rounded(net: nn.Module, precision: UpdatePrecision) -> None:
    with precision.compute():
        for layer in bf16_layers(net):
            _, weight, bias = layer.operands(torch.zeros(1))
            assert torch.equal(weight.detach(), layer.weight.detach().to(BF16))
            assert torch.equal(bias.detach(), layer.bias.detach().to(BF16))


def test_the_switch_belongs_to_one_agent() -> None:
    """Inside one agent's compute() another agent's layers stay float32 (no global switch)."""
    space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    a, b = (make_agent("sac", space, space, hidden=(8, 8), bf16=True) for _ in range(2))
    x = torch.zeros(2, 6)
    with a.precision.compute():
        assert a.critic.layers[0](x).dtype == BF16
        assert b.critic.layers[0](x).dtype == torch.float32
        assert a.critic_target.layers[0](x).dtype == BF16  # a target follows its agent
    assert a.critic.layers[0](x).dtype == torch.float32
    fp32 = make_agent("sac", space, space, hidden=(8, 8))
    with fp32.precision.compute():
        assert fp32.critic.layers[0](x).dtype == torch.float32


def test_gradients_reach_the_float32_masters_for_any_optimiser() -> None:
    """The master's .grad is the bfloat16 computation's gradient, in float32, through autograd;
    after a plain torch optimiser's step the copies are the new weights rounded."""
    net, precision = prepared_mlp()
    x = torch.randn(5, 3)
    with precision.compute():
        net(x).square().sum().backward()
    # The same computation written out on bfloat16 leaves (the output layer stays float32).
    first, second, head = (m for m in net if isinstance(m, nn.Linear))
    leaves = [t.detach().to(BF16).requires_grad_() for t in (*_wb(first), *_wb(second))]
    h = torch.relu(nn.functional.linear(x.to(BF16), leaves[0], leaves[1]))
    h = torch.relu(nn.functional.linear(h, leaves[2], leaves[3]))
    nn.functional.linear(
        h.float(), head.weight.detach(), head.bias.detach()
    ).square().sum().backward()
    for master, leaf in zip((*_wb(first), *_wb(second)), leaves, strict=True):
        assert master.grad.dtype == torch.float32
        assert torch.equal(master.grad, leaf.grad.float())
    assert head.weight.grad is not None and head.weight.grad.dtype == torch.float32
    torch.optim.SGD(net.parameters(), lr=0.5).step()
    assert_copies_are_masters_rounded(net, precision)


def _wb(layer: nn.Linear) -> tuple[nn.Parameter, nn.Parameter]:
    return layer.weight, layer.bias


def test_frozen_networks_and_targets_take_no_gradient() -> None:
    net, precision = prepared_mlp()
    target = target_copy(net)
    x = torch.randn(4, 3, requires_grad=True)
    with precision.compute(), frozen(net):
        net(x).sum().backward()
    assert x.grad is not None and all(p.grad is None for p in net.parameters())
    with precision.compute():
        out = target(torch.randn(4, 3))
        assert not out.requires_grad
        assert target[0](torch.randn(4, 3)).dtype == BF16
    assert all(p.requires_grad for p in net.parameters())


@pytest.mark.parametrize("change", ["fused_adam", "soft_update", "load_state_dict"])
def test_copies_follow_every_in_place_change_of_the_masters(change: str) -> None:
    net, precision = prepared_mlp()
    assert_copies_are_masters_rounded(net, precision)  # the copies are now cached
    if change == "fused_adam":
        opt = FusedAdam(net.parameters(), lr=0.1)
        for _ in range(3):  # the first step goes through Adam.step(), the rest direct
            opt.zero_grad()
            with precision.compute():
                net(torch.randn(4, 3)).sum().backward()
            opt.step()
            assert_copies_are_masters_rounded(net, precision)
    elif change == "soft_update":
        target = target_copy(net)
        assert_copies_are_masters_rounded(target, precision)
        soft_update(target, prepared_mlp(seed=1)[0], tau=0.5)
        assert_copies_are_masters_rounded(target, precision)
    else:
        net.load_state_dict(prepared_mlp(seed=1)[0].state_dict())
        assert_copies_are_masters_rounded(net, precision)


def test_the_float32_copy_has_no_working_copies() -> None:
    net, precision = prepared_mlp()
    plain = float32_copy(net)
    assert bf16_layers(net) and not bf16_layers(plain)
    with precision.compute():
        assert plain(torch.randn(2, 3)).dtype == torch.float32
        assert plain[0](torch.randn(2, 3)).dtype == torch.float32


def test_fused_adam_runs_step_hooks_once_per_step_and_bumps_versions() -> None:
    """Both paths (the first step through Adam.step(), later ones direct) run the instance and
    global step hooks exactly once, and say that the parameters changed in place."""
    torch.optim.Adam([nn.Parameter(torch.zeros(1))])  # torch wraps Adam.step once one exists
    param = nn.Parameter(torch.tensor([1.0, -2.0]))
    opt = FusedAdam([param], lr=0.1)
    calls: list[str] = []
    opt.register_step_pre_hook(lambda *_: calls.append("pre"))
    opt.register_step_post_hook(lambda *_: calls.append("post"))
    handle = register_optimizer_step_post_hook(lambda *_: calls.append("global"))
    try:
        for step in range(3):
            version = param._version
            param.grad = torch.tensor([0.5, 0.25])
            opt.step()
            assert calls == ["pre", "post", "global"] * (step + 1)
            assert param._version > version
    finally:
        handle.remove()
