"""Adam with a lean ``step()``, which also runs the float32-master step of bf16 updates."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Iterable
from typing import Any

import torch
from torch import nn

log = logging.getLogger(__name__)

# The private op behind Adam(fused=True); None where this torch has none by that name.
_private_fused_adam: Callable[..., Any] | None = getattr(torch, "_fused_adam_", None)


@functools.cache
def direct_step_available() -> bool:
    """Whether this torch's private ``torch._fused_adam_`` (and ``torch._foreach_add_``) exist
    with the signature the direct path calls and give ``Adam(fused=True)``'s update bit for
    bit, probed once per process on a two-element parameter. Else ``FusedAdam`` steps through
    the public ``Adam(fused=True).step()`` alone: slower by the Python overhead, same numbers."""
    if _private_fused_adam is None:
        log.info("torch has no _fused_adam_: FusedAdam uses Adam.step()")
        return False
    try:
        ref = nn.Parameter(torch.tensor([0.5, -1.5]))
        fast = nn.Parameter(ref.detach().clone())
        opts = [torch.optim.Adam([p], lr=1e-2, fused=True) for p in (ref, fast)]
        for step in range(2):
            for p, opt in zip((ref, fast), opts, strict=True):
                p.grad = torch.tensor([0.25, -0.75]) * (step + 1)
                if step == 0 or opt is opts[0]:
                    opt.step()
        state = opts[1].state[fast]
        _fused_step(
            opts[1].param_groups[0], [fast], [fast.grad], [state["exp_avg"]],
            [state["exp_avg_sq"]], [state["step"]],
        )  # fmt: skip
        ok = torch.equal(ref.detach(), fast.detach())
    except (AttributeError, TypeError, RuntimeError, NotImplementedError) as err:
        log.info("torch._fused_adam_ unusable (%s): FusedAdam uses Adam.step()", err)
        return False
    if not ok:
        log.info("torch._fused_adam_ differs from Adam(fused=True): FusedAdam uses Adam.step()")
    return ok


def _copy_all(dst: list[torch.Tensor], src: list[torch.Tensor]) -> None:
    """``dst[i].copy_(src[i])`` for all i: one ``torch._foreach_copy_`` call where this torch
    has it (private, so guarded), else a loop."""
    foreach = getattr(torch, "_foreach_copy_", None)
    with torch.no_grad():
        if foreach is not None:
            foreach(dst, src)
        else:
            for d, s in zip(dst, src, strict=True):
                d.copy_(s)


def _fused_step(
    group: dict[str, Any],
    params: list[torch.Tensor],
    grads: list[torch.Tensor],
    exp_avgs: list[torch.Tensor],
    exp_avg_sqs: list[torch.Tensor],
    steps: list[torch.Tensor],
) -> None:
    """The two kernels ``Adam(fused=True).step()`` runs for one parameter group."""
    beta1, beta2 = group["betas"]
    torch._foreach_add_(steps, 1)
    assert _private_fused_adam is not None
    _private_fused_adam(
        params, grads, exp_avgs, exp_avg_sqs, [], steps,
        amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
        weight_decay=group["weight_decay"], eps=group["eps"],
        maximize=group["maximize"], grad_scale=None, found_inf=None,
    )  # fmt: skip


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)``: the same update bit for bit, the same ``state_dict``.

    ``Adam.step()`` spends ~200 µs of Python per call (grouping tensors, lazy state, profiler
    hooks) around a kernel that takes tens of µs on these networks, and an off-policy update
    makes two or three of them. Once the first step has created the state, ``step()`` calls
    the same two kernels directly: ``torch._foreach_add_`` on the step counters, then
    ``torch._fused_adam_`` — private ops, so only when :func:`direct_step_available` finds
    them working in this torch (``direct=False`` forces the public path). Anything unusual
    (a closure, several parameter groups, amsgrad, a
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
        direct: bool | None = None,
    ) -> None:
        super().__init__(params, lr=lr, eps=eps, fused=True)
        self.direct = (
            direct_step_available() if direct is None else direct and direct_step_available()
        )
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
        fast = self.direct and self._state_lists is not None and closure is None
        if not fast or group["amsgrad"] or len(self.param_groups) > 1 or None in grads:
            loss = super().step(closure)
            self._find_state()
        else:
            _fused_step(group, group["params"], grads, *self._state_lists)
            loss = None
        if self._copies:
            _copy_all(self._copies, self._masters)
        return loss

    def _take_bf16_grads(self) -> None:
        """Each master whose bfloat16 copy has a gradient gets it as its float32 ``.grad``."""
        have = [i for i, c in enumerate(self._copies) if c.grad is not None]
        if have:
            buffers = [self._grad_buffers[i] for i in have]
            _copy_all(buffers, [self._copies[i].grad for i in have])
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
