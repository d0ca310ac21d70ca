"""How a policy samples an action: the one implementation of the three noise kinds.

Every sampled action in lab.algos comes from here — an agent exploring while it learns, its
``act(deterministic=False)``, and an exported :class:`~lab.algos.policy.Policy` built
stochastic (which is what playback, fans and ``load_policy(deterministic=False)`` use) — so
the exported policy samples exactly as the agent that made it: from the same generator
state, the same actions, bit for bit (``tests/algos/test_sampling.py``).

A policy's ``noise`` (its metadata entry, plain data) names the kind, in normalised units:

* ``{"kind": "state"}`` — the network outputs [mean, log σ] (SAC): a = tanh(mean + σ(s) ε);
* ``{"kind": "pre", "std": [...]}`` — a fixed σ before squashing (PPO): a = clip(mean + σ ε);
* ``{"kind": "post", "std": [...]}`` — noise after squashing (DDPG, TD3): a = clip(μ + n),
  n = σ ε (an agent may draw n from a stateful process instead, e.g. Ornstein-Uhlenbeck; its
  exported policy then uses the process's stationary σ).

Every ε is drawn by a CPU ``torch.Generator`` and then moved to the network's device, so a
seed gives the same numbers on every device.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Any

import torch

from lab.algos.noise import GaussianNoise
from lab.algos.seeds import SeedRNG, randn

# A noise process's draw: (batch shape, generator) -> perturbation on the CPU (lab.algos.noise).
NoiseDraw = Callable[[torch.Size, torch.Generator], torch.Tensor]


class NoiseKind(StrEnum):
    """Where a stochastic policy's Gaussian enters (see the module docstring)."""

    STATE = "state"
    PRE = "pre"
    POST = "post"


SQUASHES = ("tanh", "clip")  # how a head's output is brought into [-1, 1]
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SAC's clamp (Haarnoja et al. 2018 reference code)


def noise_spec(kind: NoiseKind, std: Sequence[float] | None = None) -> dict[str, Any]:
    """A policy's ``noise`` metadata: plain data (a checkpoint loads it weights-only).
    ``std`` (one σ per action dimension) is required for PRE and POST, absent for STATE."""
    kind = NoiseKind(kind)
    if (kind is NoiseKind.STATE) != (std is None):
        need = "takes no" if std is not None else "needs"
        raise ValueError(f"noise: kind {kind.value!r} {need} std")
    if std is None:
        return {"kind": kind.value}
    return {"kind": kind.value, "std": [float(s) for s in std]}


def check_noise(noise: Any, act_dim: int) -> NoiseKind:
    """The kind of a ``noise`` metadata entry; a ValueError naming what is wrong with it."""
    kinds = ", ".join(k.value for k in NoiseKind)
    if not isinstance(noise, dict) or noise.get("kind") not in [k.value for k in NoiseKind]:
        raise ValueError(f"noise: kind must be one of {kinds}, got {noise!r}")
    kind = NoiseKind(noise["kind"])
    if kind is not NoiseKind.STATE and len(noise.get("std", ())) != act_dim:
        raise ValueError(f"noise: kind {kind.value!r} needs std with {act_dim} values")
    return kind


def squash(x: torch.Tensor, how: str) -> torch.Tensor:
    """Into [-1, 1]: ``"tanh"`` or ``"clip"``."""
    return torch.tanh(x) if how == "tanh" else x.clamp(-1.0, 1.0)


def standard_normal(
    shape: torch.Size, generator: torch.Generator | SeedRNG | None, like: torch.Tensor
) -> torch.Tensor:
    """ε ~ N(0, I) of ``shape`` and ``like``'s dtype, drawn by ``generator`` on the CPU (None:
    torch's global RNG; a `SeedRNG`: each seed's slice from its own generator), on ``like``'s
    device."""
    return randn(shape, generator, dtype=like.dtype).to(like.device)


def gaussian(
    mean: torch.Tensor, std: torch.Tensor, generator: torch.Generator | SeedRNG | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """A reparameterised Gaussian draw u = mean + σ ε, and its ε (for a log-probability)."""
    eps = standard_normal(mean.shape, generator, mean)
    return mean + std * eps, eps


def perturb(action: torch.Tensor, noise: NoiseDraw, generator: torch.Generator) -> torch.Tensor:
    """A squashed action plus a noise draw, clipped back into [-1, 1] (the POST kind)."""
    return (action + noise(action.shape, generator).to(action.device)).clamp(-1.0, 1.0)


def sample_action(
    out: torch.Tensor, noise: dict[str, Any], how: str, act_dim: int, generator: torch.Generator
) -> torch.Tensor:
    """A draw in [-1, 1] of ``noise``'s kind (``noise_spec``) from a policy head's output
    ``out`` [..., a] (STATE: [..., 2a], mean then log σ) squashed ``how``, from ``generator``.
    (The deterministic action is ``squash(out[..., :a], how)``.)"""
    mean = out[..., :act_dim]
    kind = NoiseKind(noise["kind"])
    if kind is NoiseKind.POST:
        std = torch.tensor(noise["std"], dtype=torch.float32)
        return perturb(squash(mean, how), GaussianNoise(std), generator)  # DDPG's, σ per dim
    if kind is NoiseKind.STATE:
        std = out[..., act_dim:].clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
    else:
        std = torch.tensor(noise["std"], dtype=torch.float32, device=out.device)
    return squash(gaussian(mean, std, generator)[0], how)
