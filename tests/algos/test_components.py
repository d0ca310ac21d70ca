"""Passed-in actors and critics are held to their protocols (lab.algos.components) when the
agent is built: one error naming the component, not a shape error inside the first update."""

from __future__ import annotations

import pytest
import torch
from gymnasium import spaces
from torch import nn

from lab.algos import make_agent
from lab.algos.components import (
    CriticEnsembleNet,
    DeterministicActorNet,
    GaussianActorCriticNet,
    GaussianActorNet,
)
from lab.algos.networks import (
    CriticEnsemble,
    DeterministicActor,
    GaussianActorCritic,
    SquashedGaussianActor,
)

OBS = spaces.Box(-1.0, 1.0, (3,))
ACT = spaces.Box(-1.0, 1.0, (2,))


class NoMembersCritic(nn.Module):
    """Two Q-heads, but without the ``members`` argument TD3's actor loss passes."""

    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Linear(5, 2)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, act], -1)).T


class FlatCritic(NoMembersCritic):
    """Accepts ``members`` but returns [B], not [n, B]."""

    def forward(self, obs, act, members=None):
        return self.net(torch.cat([obs, act], -1))[:, 0]


class BareActor(nn.Module):
    """Acts, but has no policy_head for the exported policy."""

    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Linear(3, 2)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).tanh()


@pytest.mark.parametrize(
    ("algo", "parts", "message"),
    [
        ("td3", {"critic": NoMembersCritic()}, r"^critic: members=1 raised TypeError"),
        (
            "td3",
            {"critic": FlatCritic()},
            r"^critic: critic\(obs, act\) must return shape \[2, 2\]",
        ),
        ("ddpg", {"actor": BareActor()}, r"^actor: BareActor is not a DeterministicActorNet .*"),
        ("sac", {"actor": DeterministicActor(3, 2, (8,))}, r"^actor: .* no sample\(\)"),
        ("td3", {"actor": DeterministicActor(4, 2, (8,))}, r"^actor: actor\(obs \[2, d\]\) raised"),
    ],
)
def test_a_component_that_breaks_its_contract_is_named(algo, parts, message) -> None:
    with pytest.raises(TypeError, match=message):
        make_agent(algo, OBS, ACT, hidden=(8,), **parts)


def test_conforming_components_are_used_as_given() -> None:
    critic, actor = CriticEnsemble(3, 2, (8,), 2), SquashedGaussianActor(3, 2, (8,))
    assert isinstance(critic, CriticEnsembleNet) and isinstance(actor, GaussianActorNet)
    agent = make_agent("sac", OBS, ACT, hidden=(8,), actor=actor, critic=critic)
    assert agent.actor is actor and agent.critic is critic and actor.training
    assert isinstance(DeterministicActor(3, 2), DeterministicActorNet)


class NoValueModel(nn.Module):
    """A Gaussian policy without the value function PPO's update needs."""

    def __init__(self) -> None:
        super().__init__()
        self.pi = nn.Linear(3, 2)
        self.log_std = nn.Parameter(torch.zeros(2))

    def distribution(self, obs):
        mean = self.pi(obs)
        return mean, self.log_std.expand_as(mean)

    def policy_head(self):
        return nn.Sequential(self.pi), "clip"


class ScalarValueModel(NoValueModel):
    """Has value(), but returns [B, 1] where PPO expects [B]."""

    def __init__(self) -> None:
        super().__init__()
        self.v = nn.Linear(3, 1)

    def value(self, obs):
        return self.v(obs)


@pytest.mark.parametrize(
    ("model", "message"),
    [
        (NoValueModel(), r"^model: NoValueModel is not a GaussianActorCriticNet .*: no value\(\)$"),
        (ScalarValueModel(), r"^model: model\.value\(obs \[2, d\]\) must return shape \[2\]"),
        (GaussianActorCritic(4, 2, (8,)), r"^model: model\.distribution\(obs \[2, d\]\)\[0\]"),
    ],
)
def test_a_ppo_model_that_breaks_its_contract_is_named(model, message) -> None:
    with pytest.raises(TypeError, match=message):
        make_agent("ppo", OBS, ACT, hidden=(8,), model=model)


def test_a_conforming_ppo_model_is_used_as_given() -> None:
    model = GaussianActorCritic(3, 2, (8,))
    assert isinstance(model, GaussianActorCriticNet)
    assert make_agent("ppo", OBS, ACT, hidden=(8,), model=model).model is model
