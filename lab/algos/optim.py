"""Adam with a lean ``step()``, which also runs the float32-master step of bf16 updates."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import torch
from torch import nn


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)``: the same update bit for bit, the same ``state_dict``.

    ``Adam.step()`` spends ~200 µs of Python per call (grouping tensors, lazy state, profiler
    hooks) around a kernel that takes tens of µs on these networks, and an off-policy update
    makes two or three of them. Once the first step has created the state, ``step()`` calls
    the same two kernels directly: ``torch._foreach_add_`` on the step counters, then
    ``torch._fused_adam_``. Anything unusual (a closure, several parameter groups, amsgrad, a
    parameter without a gradient) goes through ``Adam.step()`` unchanged. Optimizer step hooks
    are not supported.

    ``bf16=(masters, copies)`` (see :func:`~lab.algos.precision.bf16_pairs`) names float32
    parameters whose gradients arrive on their bfloat16 working copies: ``step()`` copies those
    gradients into float32 ``.grad`` buffers of the masters, steps, and copies the masters back
    into the copies; ``zero_grad`` clears the copies' gradients too.
    """

    def __init__(
        self,
        params: Iterable[nn.Parameter],
        lr: float,
        eps: float = 1e-8,
        bf16: tuple[list[nn.Parameter], list[torch.Tensor]] = ([], []),
    ) -> None:
        super().__init__(params, lr=lr, eps=eps, fused=True)
        self._masters, self._copies = bf16
        self._grad_buffers = [torch.zeros_like(p) for p in self._masters]
        self._state_lists: tuple[list[torch.Tensor], ...] | None = None

    def add_param_group(self, param_group: dict[str, Any]) -> None:
        super().add_param_group(param_group)
        self._state_lists = None

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self._state_lists = None

    def zero_grad(self, set_to_none: bool = True) -> None:
        if not set_to_none:
            super().zero_grad(set_to_none=False)
            for c in self._copies:
                if c.grad is not None:
                    c.grad.zero_()
            return
        for p in (*self._params(), *self._copies):
            p.grad = None

    def _params(self) -> list[nn.Parameter]:
        return [p for group in self.param_groups for p in group["params"]]

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> float | None:  # type: ignore[override]
        self._take_bf16_grads()
        group = self.param_groups[0]
        grads = [p.grad for p in group["params"]]
        fast = self._state_lists is not None and closure is None and not group["amsgrad"]
        if not fast or len(self.param_groups) > 1 or any(g is None for g in grads):
            loss = super().step(closure)
            self._find_state()
        else:
            exp_avgs, exp_avg_sqs, steps = self._state_lists
            beta1, beta2 = group["betas"]
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(
                group["params"], grads, exp_avgs, exp_avg_sqs, [], steps,
                amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                weight_decay=group["weight_decay"], eps=group["eps"],
                maximize=group["maximize"], grad_scale=None, found_inf=None,
            )  # fmt: skip
            loss = None
        if self._copies:
            torch._foreach_copy_(self._copies, self._masters)
        return loss

    def _take_bf16_grads(self) -> None:
        """Each master whose bfloat16 copy has a gradient gets it as its float32 ``.grad``."""
        have = [i for i, c in enumerate(self._copies) if c.grad is not None]
        if have:
            buffers = [self._grad_buffers[i] for i in have]
            torch._foreach_copy_(buffers, [self._copies[i].grad for i in have])
            for i, b in zip(have, buffers, strict=True):
                self._masters[i].grad = b

    def _find_state(self) -> None:
        """After ``Adam.step()``: the state lists for the direct path, once all params have
        state (one parameter group only)."""
        params = self.param_groups[0]["params"]
        if len(self.param_groups) == 1 and all(self.state[p] for p in params):
            states = [self.state[p] for p in params]
            self._state_lists = tuple(
                [s[k] for s in states] for k in ("exp_avg", "exp_avg_sq", "step")
            )


# The direct path is the point: skip the profiling/hook wrapper Optimizer puts around step().
FusedAdam.step.hooked = True  # type: ignore[attr-defined]
