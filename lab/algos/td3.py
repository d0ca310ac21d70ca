"""TD3 — Twin Delayed DDPG (Fujimoto, van Hoof & Meger 2018, arXiv:1802.09477)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from lab.algos.base import frozen, soft_update
from lab.algos.buffers import Batch
from lab.algos.ddpg import DDPG, DDPGConfig
from lab.algos.hparams import hparam
from lab.algos.seeds import randn


@dataclass
class TD3Config(DDPGConfig):
    """The paper's values (section 6.1 / the authors' code): exploration σ 0.1, target policy
    smoothing σ 0.2 clipped to ±0.5, actor and targets updated every 2nd critic update."""

    policy_noise: float = hparam(0.2, ge=0)  # 0: no target policy smoothing
    noise_clip: float = hparam(0.5, ge=0)
    policy_delay: int = hparam(2, gt=0)


class TD3(DDPG):
    """DDPG plus clipped double-Q with two independent critics, target policy smoothing and
    delayed actor/target updates. Acting and exploration are DDPG's."""

    name = "td3"
    Config = TD3Config
    n_critics = 2

    def _update(self, batch: Batch) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        # Shapes [B] / [2, B], or [S, B] / [S, 2, B] for S seeds: reduce over trailing dims only.
        # Critics: y = r + γ^m (1 − terminated) min_i Q'_i(s', clip(μ'(s') + clip(ε, ±c), ±1)).
        with torch.no_grad():
            eps = randn(batch.actions.shape, self.generator) * cfg.policy_noise
            eps = eps.to(batch.actions.device)  # drawn on the CPU for every device
            eps = eps.clamp(-cfg.noise_clip, cfg.noise_clip)
            next_actions = (self.actor_target(batch.next_obs) + eps).clamp(-1.0, 1.0)
            next_q = self.critic_target(batch.next_obs, next_actions).min(dim=-2).values
            y = batch.rewards + batch.discount * (1.0 - batch.terminated) * next_q
        q = self.critic(batch.obs, batch.actions)  # [2, B]: both critics, each its own weights
        critic_loss = (q - y.unsqueeze(-2)).square().mean(dim=-1).sum(dim=-1)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.sum().backward()  # a sum over seeds: each seed's gradient is its own loss's
        self.critic_optim.step()
        metrics = {"critic_loss": critic_loss.detach(), "q": q.detach().mean(dim=(-2, -1))}

        # Delayed: actor ascends Q_1(s, μ(s)); then the targets move.
        if self.num_updates % cfg.policy_delay == 0:
            with frozen(self.critic):
                q1 = self.critic(batch.obs, self.actor(batch.obs), members=1)[..., 0, :]
                actor_loss = -q1.mean(dim=-1)
            self.actor_optim.zero_grad(set_to_none=True)
            actor_loss.sum().backward()
            self.actor_optim.step()
            soft_update(self.critic_target, self.critic, cfg.tau)
            soft_update(self.actor_target, self.actor, cfg.tau)
            metrics["actor_loss"] = actor_loss.detach()
        return metrics
