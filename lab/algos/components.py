"""What an off-policy agent needs of the actor and critic it is given, as ``typing.Protocol``s.

Components are passed in (``make_agent("td3", ..., critic=MyCritic())``) so parts can be
swapped; these protocols are the contract, and `check_components` holds a passed-in (or
default) actor and critic to it when the agent is built, with one error naming the component,
what it lacks and what a call returned — not a shape error deep inside the first update.

- DDPG / TD3 actor (`DeterministicActorNet`): ``actor(obs [B, d]) -> actions [B, a]`` in
  [-1, 1], and ``policy_head() -> (nn.Sequential, squash)`` for the exported policy.
- SAC actor (`GaussianActorNet`): the same, plus ``sample(obs, generator) -> (actions [B, a],
  log_prob [B])``.
- Critic (`CriticEnsembleNet`): ``critic(obs, actions, members=None) -> Q [n, B]`` for its
  ``n`` members (``members=1``: the first alone, ``[1, B]``).

The defaults in ``lab.algos.networks`` satisfy them. PPO's actor-critic is not covered here.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch
from torch import nn


@runtime_checkable
class DeterministicActorNet(Protocol):
    """A deterministic actor: actions in [-1, 1] and the head an exported policy runs."""

    def __call__(self, obs: torch.Tensor) -> torch.Tensor: ...

    def policy_head(self) -> tuple[nn.Sequential, str]: ...


@runtime_checkable
class GaussianActorNet(DeterministicActorNet, Protocol):
    """A stochastic actor: also a reparameterised sample and its log-probability."""

    def sample(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]: ...


@runtime_checkable
class CriticEnsembleNet(Protocol):
    """An ensemble of Q-functions evaluated together (or its first ``members``)."""

    def __call__(
        self, obs: torch.Tensor, act: torch.Tensor, members: int | None = None
    ) -> torch.Tensor: ...


# The methods each protocol adds to nn.Module's __call__ (for the error message).
_METHODS = {
    DeterministicActorNet: ("policy_head",),
    GaussianActorNet: ("policy_head", "sample"),
    CriticEnsembleNet: (),
}


def check_components(
    actor: nn.Module,
    critic: nn.Module,
    actor_protocol: type,
    obs_dim: int,
    act_dim: int,
    n_critics: int,
) -> None:
    """Raise a TypeError naming ``actor`` or ``critic`` when it lacks a method of its protocol
    or returns the wrong shape for a probe batch of two zero observations (on the module's
    device, without gradients, in eval mode; the modules are left as they were)."""
    for name, module, protocol in (
        ("actor", actor, actor_protocol),
        ("critic", critic, CriticEnsembleNet),
    ):
        if not isinstance(module, protocol):
            missing = [m for m in _METHODS[protocol] if not callable(getattr(module, m, None))]
            raise TypeError(
                f"{name}: {type(module).__name__} is not a {protocol.__name__} "
                f"(lab.algos.components): no {', '.join(missing)}()"
            )
    obs, act = _zeros(actor, obs_dim), _zeros(actor, act_dim)
    _expect("actor", actor, lambda: actor(obs), (2, act_dim), "actor(obs [2, d])")
    if actor_protocol is GaussianActorNet:
        generator = torch.Generator().manual_seed(0)  # not the agent's: its stream stays
        log_prob = lambda: actor.sample(obs, generator)[1]  # noqa: E731
        _expect("actor", actor, log_prob, (2,), "actor.sample(obs [2, d])[1]")
    obs, act = _zeros(critic, obs_dim), _zeros(critic, act_dim)
    _expect("critic", critic, lambda: critic(obs, act), (n_critics, 2), "critic(obs, act)")
    _expect("critic", critic, lambda: critic(obs, act, members=1), (1, 2), "members=1")


def _zeros(module: nn.Module, dim: int) -> torch.Tensor:
    """A probe batch [2, dim] of zeros on ``module``'s device."""
    device = next(module.parameters(), torch.empty(0)).device
    return torch.zeros(2, dim, device=device)


def _expect(name: str, module: nn.Module, call, shape: tuple[int, ...], what: str) -> None:
    """Run ``call`` as a probe and check the shape of what it returns."""
    training = module.training
    module.eval()
    try:
        with torch.no_grad():
            out = call()
    except Exception as err:  # a user's module: report what it raised, naming it
        raise TypeError(f"{name}: {what} raised {type(err).__name__}: {err}") from err
    finally:
        module.train(training)
    if tuple(out.shape) != shape:
        raise TypeError(f"{name}: {what} must return shape {list(shape)}, got {list(out.shape)}")
