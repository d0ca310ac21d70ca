"""Per-seed randomness and per-seed views of stacked networks, for training S seeds as one.

A seed-batched network (``seeds=S`` in :mod:`lab.algos.networks`) holds S independent copies
of a network; :class:`~lab.algos.seed_group.SeedGroup` trains them with the unchanged learning
step of the algorithm, run once on tensors with a leading seed dimension. Two things make each
seed the algorithm it would be alone:

* its random numbers come from its own generator, drawn in the same order and shapes as alone:
  :class:`SeedRNG` stands in for the agent's ``torch.Generator`` and :func:`randn` (what the
  learning steps and samplers call) draws ``shape[1:]`` from each seed's generator in turn;
* its weights and optimiser state map one to one onto a stand-alone agent's
  (:func:`seed_views`), so a seed's checkpoint is an ordinary agent's checkpoint.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import torch
from torch import nn

View = Callable[[torch.Tensor], torch.Tensor]


class SeedRNG:
    """S generators, one per seed; ``generators[k]`` is seed k's own stream (the same object
    as its stand-alone agent's ``generator``). Draws of shape ``[S, *rest]`` take ``rest``
    from each seed's generator, seed by seed."""

    def __init__(self, generators: Sequence[torch.Generator]) -> None:
        self.generators = list(generators)

    def randn(self, shape: Sequence[int], dtype: torch.dtype | None = None) -> torch.Tensor:
        if shape[0] != len(self.generators):
            raise ValueError(f"shape {list(shape)}: leading dimension must be the seeds")
        rest = tuple(shape[1:])
        return torch.stack([torch.randn(rest, generator=g, dtype=dtype) for g in self.generators])

    def retire(self, k: int) -> None:
        """Seed k stopped: its slot draws from a throwaway generator from now on, so its own
        generator (saved in its checkpoint) stays where the seed stopped."""
        self.generators[k] = torch.Generator().manual_seed(k)


def randn(
    shape: Sequence[int],
    generator: torch.Generator | SeedRNG | None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """``torch.randn(shape, generator=generator)``, or, for a `SeedRNG`, per-seed draws."""
    if isinstance(generator, SeedRNG):
        return generator.randn(shape, dtype)
    return torch.randn(tuple(shape), generator=generator, dtype=dtype)


class SeedNoise:
    """The exploration noise of S seeds: each seed's own noise object (the stand-alone agent's)
    fed by its own generator, on its slice ``[k]`` of an ``[S, N, a]`` action batch."""

    def __init__(self, noises: Sequence[Any]) -> None:
        self.noises = list(noises)

    def __call__(self, shape: torch.Size, generator: SeedRNG) -> torch.Tensor:
        return torch.stack(
            [n(shape[1:], g) for n, g in zip(self.noises, generator.generators, strict=True)]
        )

    def reset(self, mask: torch.Tensor) -> None:
        for k, noise in enumerate(self.noises):
            noise.reset(mask[k])

    def retire(self, k: int) -> None:
        """Seed k stopped: its slot uses a copy, so its own noise state stays as it stopped."""
        self.noises[k] = copy.deepcopy(self.noises[k])


def seed_views(
    stacked: nn.Module, single: nn.Module, k: int
) -> list[tuple[nn.Parameter, nn.Parameter, View]]:
    """For each parameter of the stand-alone module ``single``: the parameter of the
    seed-batched ``stacked`` that holds it, and the view of seed ``k``'s part of a tensor
    shaped like that parameter (the parameter itself or its Adam moments).

    Layers pair up in order: an ``EnsembleLinear`` of S seeds with an ``nn.Linear`` (the
    actors: ``weight[k]`` is the transposed Linear weight, ``bias[k, 0]`` its bias); modules
    of the same type (critic layers, SAC's temperature) with seed k's block of the leading
    dimension, ``n`` members per seed.
    """
    from lab.algos.networks import EnsembleLinear  # networks imports this module

    pairs: list[tuple[nn.Parameter, nn.Parameter, View]] = []
    mods = [m for m in stacked.modules() if any(True for _ in m.parameters(recurse=False))]
    singles = [m for m in single.modules() if any(True for _ in m.parameters(recurse=False))]
    if len(mods) != len(singles):
        raise ValueError(f"{type(single).__name__}: layers do not match the seed-batched network")
    for big, small in zip(mods, singles, strict=True):
        linear = isinstance(big, EnsembleLinear) and isinstance(small, nn.Linear)
        if not linear and type(big) is not type(small):
            raise ValueError(f"{type(small).__name__}: no seed view of {type(big).__name__}")
        for (name, p_big), (_, p_small) in zip(
            big.named_parameters(recurse=False), small.named_parameters(recurse=False), strict=True
        ):
            if linear:
                view = _linear_weight(k) if name == "weight" else _linear_bias(k)
            else:
                view = _block(k, p_small.shape)
            if view(p_big).shape != p_small.shape:
                raise ValueError(f"{type(small).__name__}.{name}: shapes do not match")
            pairs.append((p_big, p_small, view))
    return pairs


def _linear_weight(k: int) -> View:
    return lambda t: t[k].mT


def _linear_bias(k: int) -> View:
    return lambda t: t[k, 0]


def _block(k: int, shape: torch.Size) -> View:
    n = shape[0] if len(shape) else 1
    return lambda t: t[k * n : (k + 1) * n].reshape(shape)
