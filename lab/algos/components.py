"""What an agent needs of the networks it is given, as ``typing.Protocol``s.

Components are passed in (``make_agent("td3", ..., critic=MyCritic())``) so parts can be
swapped; these protocols are the contract, and `check_components` (off-policy actor and
critic) and `check_actor_critic` (PPO's model) hold a passed-in (or default) network to it when
the agent is built, with one error naming the component, what it lacks and what a call
returned — not a shape error deep inside the first update.

- DDPG / TD3 actor (`DeterministicActorNet`): ``actor(obs [B, d]) -> actions [B, a]`` in
  [-1, 1], and ``policy_head() -> (nn.Sequential, squash)`` for the exported policy.
- SAC actor (`GaussianActorNet`): the same, plus ``sample(obs, generator) -> (actions [B, a],
  log_prob [B])``.
- Critic (`CriticEnsembleNet`): ``critic(obs, actions, members=None) -> Q [n, B]`` for its
  ``n`` members (``members=1``: the first alone, ``[1, B]``).
- PPO model (`GaussianActorCriticNet`): ``distribution(obs) -> (mean [B, a], log_std [B, a])``
  of the pre-clip Gaussian, ``value(obs) -> V [B]``, ``policy_head()`` and the parameter
  ``log_std [a]`` (the exported policy's noise).

The defaults in ``lab.algos.networks`` satisfy them.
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


@runtime_checkable
class GaussianActorCriticNet(Protocol):
    """PPO's policy and value function: a Gaussian with a state-independent log σ, and V(s)."""

    log_std: torch.Tensor

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]: ...

    def value(self, obs: torch.Tensor) -> torch.Tensor: ...

    def policy_head(self) -> tuple[nn.Sequential, str]: ...


# What each protocol adds to nn.Module's __call__ (for the error message; "()": a method).
_MEMBERS = {
    DeterministicActorNet: ("policy_head()",),
    GaussianActorNet: ("policy_head()", "sample()"),
    CriticEnsembleNet: (),
    GaussianActorCriticNet: ("distribution()", "value()", "policy_head()", "log_std"),
}


def check_components(
    actor: nn.Module,
    critic: nn.Module,
    actor_protocol: type,
    obs_dim: int,
    act_dim: int,
    n_critics: int,
    seeds: int | None = None,
) -> None:
    """Raise a TypeError naming ``actor`` or ``critic`` when it lacks a method of its protocol
    or returns the wrong shape for a probe batch of two zero observations (on the module's
    device, without gradients, in eval mode; the modules are left as they were). ``seeds=S``:
    seed-batched networks, every shape with a leading ``S``."""
    for name, module, protocol in (
        ("actor", actor, actor_protocol),
        ("critic", critic, CriticEnsembleNet),
    ):
        _check_members(name, module, protocol)
    lead = () if seeds is None else (seeds,)
    obs, act = _zeros(actor, obs_dim, lead), _zeros(actor, act_dim, lead)
    _expect("actor", actor, lambda: actor(obs), (*lead, 2, act_dim), "actor(obs [2, d])")
    if actor_protocol is GaussianActorNet:
        generator = torch.Generator().manual_seed(0)  # not the agent's: its stream stays
        log_prob = lambda: actor.sample(obs, generator)[1]  # noqa: E731
        _expect("actor", actor, log_prob, (*lead, 2), "actor.sample(obs [2, d])[1]")
    obs, act = _zeros(critic, obs_dim, lead), _zeros(critic, act_dim, lead)
    _expect("critic", critic, lambda: critic(obs, act), (*lead, n_critics, 2), "critic(obs, act)")
    _expect("critic", critic, lambda: critic(obs, act, members=1), (*lead, 1, 2), "members=1")


def check_actor_critic(model: nn.Module, obs_dim: int, act_dim: int) -> None:
    """Raise a TypeError naming ``model`` when it lacks a member of `GaussianActorCriticNet` or
    returns the wrong shape for a probe batch of two zero observations (as
    `check_components`)."""
    _check_members("model", model, GaussianActorCriticNet)
    obs = _zeros(model, obs_dim)
    for i, part in enumerate(("mean", "log_std")):
        what = f"model.distribution(obs [2, d])[{i}] ({part})"
        _expect("model", model, lambda i=i: model.distribution(obs)[i], (2, act_dim), what)
    _expect("model", model, lambda: model.value(obs), (2,), "model.value(obs [2, d])")
    if tuple(model.log_std.shape) != (act_dim,):
        raise TypeError(
            f"model: log_std must have shape [{act_dim}], got {list(model.log_std.shape)}"
        )


def _check_members(name: str, module: nn.Module, protocol: type) -> None:
    """A TypeError naming what ``module`` lacks of ``protocol``."""
    if isinstance(module, protocol):
        return
    missing = [
        m
        for m in _MEMBERS[protocol]
        if not (callable(getattr(module, m[:-2], None)) if m.endswith("()") else hasattr(module, m))
    ]
    raise TypeError(
        f"{name}: {type(module).__name__} is not a {protocol.__name__} "
        f"(lab.algos.components): no {', '.join(missing)}"
    )


def _zeros(module: nn.Module, dim: int, lead: tuple[int, ...] = ()) -> torch.Tensor:
    """A probe batch [*lead, 2, dim] of zeros on ``module``'s device."""
    device = next(module.parameters(), torch.empty(0)).device
    return torch.zeros(*lead, 2, dim, device=device)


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
