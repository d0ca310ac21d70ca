"""bfloat16 updates on float32 master weights (``OffPolicyConfig.bf16``): the one module that
knows about precision.

The interface is `UpdatePrecision`, one per agent::

    precision = UpdatePrecision(bf16=True)
    precision.prepare(actor, critic)        # their bf16 layers get working copies
    critic_target = target_copy(critic)     # a copy of a prepared network follows the same agent
    with precision.compute():               # inside: those layers compute in bfloat16
        loss = ...; loss.backward(); optimiser.step()

and, for layer authors, the `Bf16Layer` mixin (lab's ``Linear`` and ``EnsembleLinear``). Nothing
else in lab.algos knows that working copies exist: ``frozen``, ``target_copy``, ``soft_update``,
the optimiser and ``load_state_dict`` act on the float32 parameters only, because a working
copy is a cache that follows its master by itself:

* it is the master cast to bfloat16, made again whenever the master has changed in place (an
  optimiser step, a soft update, a loaded checkpoint: each bumps the tensor's version counter —
  torch's fused Adam kernel alone does not, so lab's ``FusedAdam`` bumps them itself; an
  optimiser that updates weights behind torch's back would leave the copies stale);
* it is made with autograd on, so the cast's backward carries the gradient, in float32, into
  the master's ``.grad`` — the optimiser (and its step hooks) sees ordinary float32 gradients;
* it is detached where the master takes no gradient (a frozen critic in the actor loss, a
  target network), so no gradient flows into a frozen network.

Outside ``compute()`` (acting, evaluation, the exported policy, checkpoints) every layer uses
its float32 parameters as if the copies did not exist. The switch is this object's state, not
a global one: agents do not share it, and a deep copy of a prepared network (a target network)
keeps following the switch of the agent that owns the original.

Why not ``torch.autocast``: it casts every weight inside every call (the target and the frozen
critic are not in its cache), casts each gradient back in its own autograd node, and puts its
dispatch in front of every op — on this library's small MLPs that ate most of what the bf16
matmuls save. Output heads stay float32 (Q-values of a few hundred would lose their units digit
in bfloat16), and so do the losses and everything outside the layers.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch
from torch import nn


class UpdatePrecision:
    """An agent's precision for its updates: float32, or bfloat16 hidden layers (``bf16``).

    ``prepare`` gives the networks' bf16 layers their working copies (nothing when ``bf16`` is
    False); ``compute`` is the block in which those layers compute in bfloat16. The switch is
    plain state of this object, so, like the rest of an agent, it is for one thread at a time:
    acting on the agent from another thread during an update would compute in bfloat16 too.
    """

    def __init__(self, bf16: bool) -> None:
        self.bf16 = bf16
        self.active = False  # True inside compute(): read by the prepared layers

    def prepare(self, *modules: nn.Module) -> None:
        """Give every ``bf16=True`` `Bf16Layer` of ``modules`` a working copy tied to this
        switch (when ``bf16``; a layer prepared before keeps its copy)."""
        if not self.bf16:
            return
        for module in modules:
            for layer in module.modules():
                if isinstance(layer, Bf16Layer) and layer.bf16 and layer.working is None:
                    layer.working = WorkingCopy(self)

    @contextmanager
    def compute(self) -> Iterator[None]:
        """The prepared layers compute in bfloat16 inside this block (a no-op for float32)."""
        before, self.active = self.active, self.bf16
        try:
            yield
        finally:
            self.active = before


class WorkingCopy:
    """A `Bf16Layer`'s bfloat16 cache of its ``weight`` and ``bias`` (see the module docstring):
    per master, the version counter it was cast at and the cast."""

    def __init__(self, switch: UpdatePrecision) -> None:
        self.switch = switch
        self._cache: list[tuple[int, torch.Tensor] | None] = [None, None]

    def __deepcopy__(self, memo: dict[int, Any]) -> WorkingCopy:
        """A copy starts with an empty cache (its masters are new tensors) and follows the same
        switch — the copied one where the switch itself is part of this deep copy."""
        return WorkingCopy(memo.get(id(self.switch), self.switch))

    def operands(self, weight: torch.Tensor, bias: torch.Tensor) -> list[torch.Tensor]:
        """The bfloat16 (weight, bias) to compute with now."""
        return [self._current(0, weight), self._current(1, bias)]

    def _current(self, i: int, master: torch.Tensor) -> torch.Tensor:
        entry = self._cache[i]
        if entry is None or entry[0] != master._version:
            entry = self._cache[i] = (master._version, _cast(master))
        return entry[1] if master.requires_grad else entry[1].detach()


def _cast(master: torch.Tensor) -> torch.Tensor:
    """``master`` in bfloat16, with the cast's gradient path to ``master`` even while it is
    frozen: the critic is first used after its optimiser step frozen, in the actor loss, and
    then, unfrozen, in the next critic loss — one cast serves both (``_current`` detaches it
    while the master is frozen, so no gradient reaches a frozen network)."""
    frozen = master.is_leaf and not master.requires_grad
    with torch.enable_grad():  # also inside no_grad blocks (targets): the cast carries the path
        if frozen:
            master.requires_grad_(True)
        try:
            return master.to(torch.bfloat16)
        finally:
            if frozen:
                master.requires_grad_(False)


class Bf16Layer:
    """Mixin for a layer (an ``nn.Module``) with float32 ``weight`` and ``bias`` that may
    compute in bfloat16: its ``forward`` computes with ``operands(x)``.

    ``bf16 = False`` marks a layer that always stays float32 (the output heads). ``working``
    is its `WorkingCopy` once an `UpdatePrecision` prepared it.
    """

    weight: nn.Parameter
    bias: nn.Parameter
    bf16: bool = True
    working: WorkingCopy | None = None

    def operands(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(input, weight, bias) to compute with: bfloat16 working copies inside its switch's
        ``compute()``, else the float32 parameters; the input is cast to match."""
        working = self.working
        if working is not None and working.switch.active:
            weight, bias = working.operands(self.weight, self.bias)
            return x.to(torch.bfloat16), weight, bias
        return x.float(), self.weight, self.bias


def float32_copy(module: nn.Module) -> nn.Module:
    """A deep copy of ``module`` without working copies: float32 only, tied to no agent (the
    exported policy)."""
    module = copy.deepcopy(module)
    for layer in module.modules():
        if isinstance(layer, Bf16Layer):
            layer.working = None
    return module
