"""DDPG — Deep Deterministic Policy Gradient (Lillicrap et al. 2016, arXiv:1509.02971)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from gymnasium import spaces
from torch import nn

from lab.algos.base import frozen, soft_update, target_copy
from lab.algos.buffers import Batch
from lab.algos.hparams import hparam
from lab.algos.networks import DeterministicActor
from lab.algos.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from lab.algos.offpolicy import OffPolicyAgent, OffPolicyConfig
from lab.algos.sampling import NoiseKind, noise_spec, perturb


@dataclass
class DDPGConfig(OffPolicyConfig):
    """DDPG as re-tuned by Fujimoto et al. 2018 ("OurDDPG": the shared off-policy defaults,
    Gaussian exploration σ = 0.1 instead of the original paper's Ornstein-Uhlenbeck noise —
    pass ``noise=OrnsteinUhlenbeckNoise()`` for the original)."""

    exploration_noise: float = hparam(0.1, ge=0)  # 0: act greedily after warm-up


class DDPG(OffPolicyAgent):
    """One critic Q(s, a), a deterministic actor μ(s), target copies of both."""

    name = "ddpg"
    Config = DDPGConfig
    n_critics = 1

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        noise: GaussianNoise | OrnsteinUhlenbeckNoise | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        self.actor_target = target_copy(self.actor)
        self.noise = noise or GaussianNoise(self.cfg.exploration_noise)

    def _make_actor(self) -> nn.Module:
        return DeterministicActor(self.obs_dim, self.act_dim, self.cfg.hidden, self.seeds)

    def _explore(self, obs: torch.Tensor) -> torch.Tensor:
        return perturb(self.actor(obs), self.noise, self.generator)  # clip(μ(s) + n)

    def _policy_noise(self) -> dict[str, Any]:
        return noise_spec(NoiseKind.POST, [self.noise.std] * self.act_dim)

    def _on_episode_end(self, done: torch.Tensor) -> None:
        self.noise.reset(done)

    def _update(self, batch: Batch) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        # Shapes [B], or [S, B] for S seeds: reduce over the trailing dimension only.
        # Critic: regress Q(s, a) on y = r + γ^m (1 − terminated) Q'(s', μ'(s')) (m steps).
        with torch.no_grad():
            next_actions = self.actor_target(batch.next_obs)
            next_q = self.critic_target(batch.next_obs, next_actions)[..., 0, :]
            y = batch.rewards + batch.discount * (1.0 - batch.terminated) * next_q
        q = self.critic(batch.obs, batch.actions)[..., 0, :]
        critic_loss = (q - y).square().mean(dim=-1)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.sum().backward()  # a sum over seeds: each seed's gradient is its own loss's
        self.critic_optim.step()

        # Actor: ascend Q(s, μ(s)).
        with frozen(self.critic):
            actor_loss = -self.critic(batch.obs, self.actor(batch.obs), members=1)[..., 0, :]
            actor_loss = actor_loss.mean(dim=-1)
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.sum().backward()
        self.actor_optim.step()

        soft_update(self.critic_target, self.critic, cfg.tau)
        soft_update(self.actor_target, self.actor, cfg.tau)
        return {
            "critic_loss": critic_loss.detach(),
            "actor_loss": actor_loss.detach(),
            "q": q.detach().mean(dim=-1),
        }

    def _components(self) -> dict[str, Any]:
        return {**super()._components(), "actor_target": self.actor_target, "noise": self.noise}
