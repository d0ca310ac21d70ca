"""Adam with a lean ``step()``: ``torch.optim.Adam(fused=True)``'s update with less Python."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Iterable
from itertools import chain
from typing import Any

import torch
from torch import nn
from torch.autograd.graph import increment_version

# The registries of global step hooks, which torch's own step wrapper reads the same way.
from torch.optim.optimizer import _global_optimizer_post_hooks, _global_optimizer_pre_hooks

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


def _adam_algorithm() -> Callable[..., float | None]:
    """``torch.optim.Adam.step`` beneath the hook-running wrapper torch puts around an
    optimiser class's ``step`` once one exists (marked ``hooked``; it keeps the inner function
    as ``__wrapped__``, as ``functools.wraps`` does): ``FusedAdam.step`` has run the step hooks
    already, so its fallback must not run them a second time."""
    step = torch.optim.Adam.step
    return step.__wrapped__ if getattr(step, "hooked", False) else step


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)``: the same update bit for bit, the same ``state_dict``.

    ``Adam.step()`` spends ~200 µs of Python per call (grouping tensors, lazy state, profiler
    hooks) around a kernel that takes tens of µs on these networks, and an off-policy update
    makes two or three of them. Once the first step has created the state, ``step()`` calls
    the same two kernels directly: ``torch._foreach_add_`` on the step counters, then
    ``torch._fused_adam_`` — private ops, so only when :func:`direct_step_available` finds
    them working in this torch (``direct=False`` forces the public path). Anything unusual
    (a closure, several parameter groups, amsgrad, a parameter without a gradient) goes
    through ``Adam.step()``'s algorithm unchanged.

    Step hooks work: ``step()`` runs the global and this optimiser's pre- and post-hooks
    (``register_optimizer_step_pre_hook``, ``register_step_pre_hook``, ...) in torch's order,
    as the wrapper torch puts around an optimiser's ``step`` does. That wrapper is left out
    (`_patch_step_function`) because of the profiler record it opens: inside it the fused
    kernel took 50-80 µs more per step on 256-wide networks (measured interleaved, 250 against
    320 µs for a twin critic), ~2% of an update.

    It knows nothing of precision: in bf16 updates (:mod:`lab.algos.precision`) the float32
    parameters receive float32 gradients through autograd like any others.
    """

    def __init__(
        self,
        params: Iterable[nn.Parameter],
        lr: float,
        eps: float = 1e-8,
        direct: bool | None = None,
    ) -> None:
        super().__init__(params, lr=lr, eps=eps, fused=True)
        self.direct = (
            direct_step_available() if direct is None else direct and direct_step_available()
        )
        self._state_lists: tuple[list[torch.Tensor], ...] | None = None

    def add_param_group(self, param_group: dict[str, Any]) -> None:
        super().add_param_group(param_group)
        self._state_lists = None

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self._state_lists = None

    def _patch_step_function(self) -> None:
        """Torch's version wraps the class's ``step`` in the profiler record described above;
        ``step`` runs the hooks itself, so only the name ``zero_grad`` profiles under is set."""
        self._zero_grad_profile_name = f"Optimizer.zero_grad#{type(self).__name__}.zero_grad"

    def zero_grad(self, set_to_none: bool = True) -> None:
        """As ``Optimizer.zero_grad``, without its profiler record for the common case."""
        if not set_to_none:
            super().zero_grad(set_to_none=False)
            return
        for group in self.param_groups:
            for p in group["params"]:
                p.grad = None

    def step(self, closure: Callable[[], float] | None = None) -> float | None:  # type: ignore[override]
        """Adam's update between the step hooks. A pre-hook may return new ``(args, kwargs)``
        for the step (``args`` starts with the optimiser, as torch passes them)."""
        args: tuple[Any, ...] = (self,) if closure is None else (self, closure)
        kwargs: dict[str, Any] = {}
        for hook in chain(
            _global_optimizer_pre_hooks.values(), self._optimizer_step_pre_hooks.values()
        ):
            result = hook(self, args, kwargs)
            if result is not None:
                args, kwargs = result
        loss = self._update(*args[1:], **kwargs)
        for hook in chain(
            self._optimizer_step_post_hooks.values(), _global_optimizer_post_hooks.values()
        ):
            hook(self, args, kwargs)
        return loss

    @torch.no_grad()
    def _update(self, closure: Callable[[], float] | None = None) -> float | None:
        """The update itself: the direct kernels, or ``Adam.step()``'s algorithm."""
        group = self.param_groups[0]
        grads = [p.grad for p in group["params"]]
        fast = self.direct and self._state_lists is not None and closure is None
        if not fast or group["amsgrad"] or len(self.param_groups) > 1 or None in grads:
            loss = _adam_algorithm()(self, closure)
            self._find_state()
        else:
            _fused_step(group, group["params"], grads, *self._state_lists)
            loss = None
        # The fused kernel updates in place without bumping the parameters' version counters
        # (every other in-place torch op does): bump them, so autograd's checks and whatever
        # caches on versions (lab.algos.precision's working copies) see the update.
        increment_version([p for g in self.param_groups for p in g["params"]])
        return loss

    def _find_state(self) -> None:
        """After ``Adam.step()``: the state lists for the direct path, once all params have
        state (one parameter group only)."""
        params = self.param_groups[0]["params"]
        if len(self.param_groups) == 1 and all(self.state[p] for p in params):
            states = [self.state[p] for p in params]
            self._state_lists = tuple(
                [s[k] for s in states] for k in ("exp_avg", "exp_avg_sq", "step")
            )
