"""SAC — Soft Actor-Critic with automatic temperature (Haarnoja et al. 2018, arXiv:1812.05905)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from gymnasium import spaces
from torch import nn

from lab.algos.base import frozen, make_adam, soft_update
from lab.algos.buffers import Batch
from lab.algos.components import GaussianActorNet
from lab.algos.hparams import hparam
from lab.algos.networks import SquashedGaussianActor
from lab.algos.offpolicy import OffPolicyAgent, OffPolicyConfig
from lab.algos.sampling import NoiseKind, noise_spec


@dataclass
class SACConfig(OffPolicyConfig):
    """The paper's values (appendix D): the shared off-policy defaults, α learned from
    ``init_alpha`` = 1.0 towards the target entropy −|A| (``target_entropy=None``), actor and
    α updated with every critic update. ``policy_delay`` = d updates them on every d-th
    critic update only, as TD3 does its actor (Fujimoto et al. 2018): the actor's half of the
    update's arithmetic is spent d times less often."""

    init_alpha: float = hparam(1.0, gt=0)
    target_entropy: float | None = hparam(None)  # None: −|A|
    policy_delay: int = hparam(1, gt=0)  # 1: the paper's


class Temperature(nn.Module):
    """SAC's entropy temperature α, learned as log α (one per seed, ``[S]``, with ``seeds``)."""

    def __init__(self, init_alpha: float, seeds: int | None = None) -> None:
        super().__init__()
        shape = () if seeds is None else (seeds,)
        self.log_alpha = nn.Parameter(torch.full(shape, float(init_alpha)).log())

    def forward(self) -> torch.Tensor:
        return self.log_alpha.exp()


class SAC(OffPolicyAgent):
    """Two independent soft Q-critics, a tanh-squashed Gaussian actor, learned temperature."""

    name = "sac"
    Config = SACConfig
    actor_protocol = GaussianActorNet
    n_critics = 2

    def __init__(
        self, observation_space: spaces.Box, action_space: spaces.Box, **kwargs: Any
    ) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        self.temperature = Temperature(self.cfg.init_alpha, self.seeds)
        self.alpha_optim = make_adam(self.temperature, self.cfg.learning_rate)
        te = self.cfg.target_entropy
        self.target_entropy = -float(self.act_dim) if te is None else te

    def _make_actor(self) -> nn.Module:
        return SquashedGaussianActor(self.obs_dim, self.act_dim, self.cfg.hidden, self.seeds)

    def _explore(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor.sample(obs, self.generator)[0]  # tanh(μ + σ ε): sampling.gaussian

    def _policy_noise(self) -> dict[str, Any]:
        return noise_spec(NoiseKind.STATE)

    def _update(self, batch: Batch) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        # Shapes [B] / [2, B], or [S, B] / [S, 2, B] for S seeds: reduce over trailing dims only.
        alpha = self.temperature().detach().unsqueeze(-1)  # broadcast over the batch
        # Soft Q: y = r + γ^m (1 − terminated) (min_i Q'_i(s', a') − α log π(a'|s')), a' ~ π(s').
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.sample(batch.next_obs, self.generator)
            next_q = self.critic_target(batch.next_obs, next_actions).min(dim=-2).values
            y = batch.rewards + batch.discount * (1.0 - batch.terminated) * (
                next_q - alpha * next_log_prob
            )
        q = self.critic(batch.obs, batch.actions)  # [2, B]: both critics, each its own weights
        critic_loss = (q - y.unsqueeze(-2)).square().mean(dim=-1).sum(dim=-1)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.sum().backward()  # a sum over seeds: each seed's gradient is its own loss's
        self.critic_optim.step()

        metrics = {"critic_loss": critic_loss.detach(), "alpha": alpha.squeeze(-1)}
        soft_update(self.critic_target, self.critic, cfg.tau)
        if self.num_updates % cfg.policy_delay != 0:
            return metrics

        # Policy: minimise E[α log π(a|s) − min_i Q_i(s, a)], a reparameterised.
        actions, log_prob = self.actor.sample(batch.obs, self.generator)
        with frozen(self.critic):
            q_pi = self.critic(batch.obs, actions).min(dim=-2).values
        actor_loss = (alpha * log_prob - q_pi).mean(dim=-1)
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.sum().backward()
        self.actor_optim.step()

        # Temperature: minimise E[−log α (log π(a|s) + H_target)] (in log α, as the authors' code).
        log_alpha = self.temperature.log_alpha.unsqueeze(-1)
        alpha_loss = -(log_alpha * (log_prob.detach() + self.target_entropy)).mean(dim=-1)
        self.alpha_optim.zero_grad(set_to_none=True)
        alpha_loss.sum().backward()
        self.alpha_optim.step()
        return metrics | {
            "actor_loss": actor_loss.detach(),
            "entropy": -log_prob.detach().mean(dim=-1),
        }

    def _components(self) -> dict[str, Any]:
        return {
            **super()._components(),
            "temperature": self.temperature,
            "alpha_optim": self.alpha_optim,
        }
