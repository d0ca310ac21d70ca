"""bfloat16 updates on float32 master weights (``OffPolicyConfig.bf16``).

Each hidden layer of lab's networks may hold a bfloat16 *working copy* of its float32 weight and
bias. Inside :func:`bf16_compute` those layers compute in bfloat16 on the copies; everywhere else
(acting, the exported policy, checkpoints) the float32 parameters are used as if the copies did
not exist. The optimiser (:class:`~lab.algos.optim.FusedAdam`) takes the copies' gradients into
the masters, steps the masters in float32 and refreshes the copies — two foreach copies per step.

Why not ``torch.autocast``: it casts every weight inside every call (the target and the frozen
critic are not in its cache), casts each gradient back in its own autograd node, and puts its
dispatch in front of every op — on this library's small MLPs that ate most of what the bf16
matmuls save. Output heads stay float32 (Q-values of a few hundred would lose their units digit
in bfloat16), and so do the losses and everything outside the layers.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import nn

_state = threading.local()


@contextmanager
def bf16_compute(enabled: bool = True) -> Iterator[None]:
    """Layers with working copies compute in bfloat16 inside this block (per thread)."""
    before = getattr(_state, "enabled", False)
    _state.enabled = enabled
    try:
        yield
    finally:
        _state.enabled = before


class Bf16Layer:
    """Mixin for a layer (an ``nn.Module``) with float32 ``weight`` and ``bias`` that may
    compute in bfloat16.

    ``bf16 = False`` marks a layer that always stays float32 (the output heads). ``working``
    holds the bfloat16 copies (weight, bias) once :func:`add_bf16_copies` gave it some.
    """

    weight: nn.Parameter
    bias: nn.Parameter
    bf16: bool = True
    working: tuple[torch.Tensor, torch.Tensor] | None = None

    def operands(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(input, weight, bias) to compute with: the bfloat16 copies inside
        :func:`bf16_compute`, else the float32 parameters; the input is cast to match."""
        if self.working is not None and getattr(_state, "enabled", False):
            return x.to(torch.bfloat16), *self.working
        return x.float(), self.weight, self.bias


def _refresh_after_load(layer: nn.Module, incompatible_keys: object) -> None:
    refresh_bf16_copies(layer)


def add_bf16_copies(module: nn.Module) -> None:
    """Give every ``bf16=True`` layer of ``module`` its bfloat16 working copies, kept in step
    with the float32 weights after ``load_state_dict``."""
    for layer in module.modules():
        if isinstance(layer, Bf16Layer) and layer.bf16 and layer.working is None:
            layer.working = tuple(
                p.detach().to(torch.bfloat16).requires_grad_(p.requires_grad)
                for p in (layer.weight, layer.bias)
            )
            layer.register_load_state_dict_post_hook(_refresh_after_load)


def without_bf16_copies(module: nn.Module) -> nn.Module:
    """``module`` with its working copies dropped (the exported policy is float32 only)."""
    for layer in module.modules():
        if isinstance(layer, Bf16Layer):
            layer.working = None
    return module


def bf16_pairs(module: nn.Module) -> tuple[list[nn.Parameter], list[torch.Tensor]]:
    """(float32 masters, their bfloat16 copies) of ``module``, in matching order."""
    masters: list[nn.Parameter] = []
    copies: list[torch.Tensor] = []
    for layer in module.modules():
        if isinstance(layer, Bf16Layer) and layer.working is not None:
            masters += [layer.weight, layer.bias]
            copies += layer.working
    return masters, copies


def refresh_bf16_copies(module: nn.Module) -> None:
    """Copy ``module``'s float32 weights into its bfloat16 copies (after a load or a soft
    update; the optimiser does it itself after each step)."""
    masters, copies = bf16_pairs(module)
    if copies:
        with torch.no_grad():
            torch._foreach_copy_(copies, masters)
