"""PPO — Proximal Policy Optimization, clipped objective (Schulman et al. 2017, arXiv:1707.06347).

Collects ``n_steps`` vector steps from all envs, computes GAE(λ) advantages, then runs
``n_epochs`` passes of minibatch updates on the clipped surrogate. Observations and rewards are
normalised with running statistics (as OpenAI Baselines' MuJoCo setup, VecNormalize); the
statistics are part of the checkpoint and of the exported policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn

from lab.algos.base import Agent, Callback, LoopStep, make_adam, seeded_build
from lab.algos.buffers import RolloutBuffer
from lab.algos.components import check_actor_critic
from lab.algos.hparams import hparam
from lab.algos.networks import GaussianActorCritic
from lab.algos.normalize import RunningMeanStd
from lab.algos.sampling import NoiseKind, gaussian, noise_spec, squash

OBS_CLIP = 10.0  # normalised observations and rewards are clipped to ±10 (VecNormalize's value)


@dataclass
class PPOConfig:
    """The paper's MuJoCo values (table 3): horizon 2048, Adam 3e-4, 10 epochs, minibatch 64,
    γ 0.99, λ 0.95, clip 0.2, 64×64 tanh networks; Adam ε 1e-5, gradient-norm clip 0.5 and
    value coefficient 0.5 from OpenAI Baselines' ``ppo2``. ``n_steps`` is per env.
    ``clip_range_vf`` (None = off) clips the value update as ``ppo2`` does. ``anneal_lr`` decays
    the step size linearly from ``learning_rate`` to 0 over the ``total_steps`` of ``learn``
    (the paper's Atari setting, table 5; off by default as in its MuJoCo runs): late updates
    then stay small when the policy's σ has shrunk and a fixed step size moves the ratio far.
    ``log_std_init`` is the starting log σ of the state-independent Gaussian (0: σ = 1 in the
    normalised action range, the paper's; SB3 calls it the same): a smaller σ explores less
    wildly where a clipped action range makes σ = 1 mostly saturate."""

    hidden: tuple[int, ...] = hparam((64, 64), gt=0)  # units per hidden layer
    learning_rate: float = hparam(3e-4, gt=0)
    n_steps: int = hparam(2048, gt=0)  # per env
    batch_size: int = hparam(64, gt=0)
    n_epochs: int = hparam(10, gt=0)
    gamma: float = hparam(0.99, gt=0, le=1)
    gae_lambda: float = hparam(0.95, ge=0, le=1)  # 0: one-step TD advantages, 1: Monte Carlo
    clip_range: float = hparam(0.2, gt=0)
    clip_range_vf: float | None = hparam(None, gt=0)  # None: the value update is not clipped
    ent_coef: float = hparam(0.0, ge=0)  # 0: no entropy bonus
    vf_coef: float = hparam(0.5, gt=0)
    max_grad_norm: float = hparam(0.5, gt=0)
    adam_eps: float = hparam(1e-5, gt=0)
    normalize_advantage: bool = True
    normalize_obs: bool = True
    normalize_reward: bool = True
    anneal_lr: bool = False
    log_std_init: float = hparam(0.0, ge=-5.0, le=2.0)  # 0: σ = 1 (the paper's)


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, exp(log_std)²), summed over the action dimensions."""
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z.square() - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


class PPO(Agent):
    """Clipped-surrogate PPO with GAE. ``model`` (policy + value) may be passed in; it is
    checked against `~lab.algos.components.GaussianActorCriticNet` when the agent is built."""

    name = "ppo"
    Config = PPOConfig

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        num_envs: int = 1,
        seed: int = 0,
        model: nn.Module | None = None,
        **hparams: Any,
    ) -> None:
        super().__init__(observation_space, action_space, num_envs=num_envs, seed=seed, **hparams)
        cfg = self.cfg
        self.model = model or seeded_build(
            seed,
            lambda: GaussianActorCritic(self.obs_dim, self.act_dim, cfg.hidden, cfg.log_std_init),
        )
        check_actor_critic(self.model, self.obs_dim, self.act_dim)
        self.optim = make_adam(self.model, cfg.learning_rate, eps=cfg.adam_eps)
        self.rollout = RolloutBuffer(cfg.n_steps, num_envs, self.obs_dim, self.act_dim)
        self.obs_rms = RunningMeanStd((self.obs_dim,))
        self.ret_rms = RunningMeanStd(())
        self.returns = torch.zeros(num_envs, dtype=torch.float64)  # for reward scaling

    # --- normalisation ------------------------------------------------------------------------
    def _norm_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_rms.normalize(obs, OBS_CLIP) if self.cfg.normalize_obs else obs

    def _scale_rewards(
        self, rewards: torch.Tensor, done: torch.Tensor, valid: torch.Tensor
    ) -> torch.Tensor:
        """r / std(discounted return), the running-return scaling of Baselines' VecNormalize."""
        self.returns = torch.where(valid, self.returns * self.cfg.gamma + rewards, self.returns)
        self.ret_rms.update(self.returns[valid])
        self.returns[done] = 0.0
        scaled = rewards / torch.sqrt(self.ret_rms.var.float() + 1e-8)
        return scaled.clamp(-OBS_CLIP, OBS_CLIP)

    def _on_envs_reset(self) -> None:
        """New episodes: the discounted returns behind the reward scaling start again at 0
        (as VecNormalize.reset does)."""
        self.returns.zero_()

    # --- acting -------------------------------------------------------------------------------
    def _distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log σ) on the CPU for normalised CPU observations, computed on the device."""
        mean, log_std = self.model.distribution(obs.to(self.device))
        return mean.cpu(), log_std.cpu()

    def _value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.model.value(obs.to(self.device)).cpu()

    def _act(self, obs: torch.Tensor, deterministic: bool) -> torch.Tensor:
        mean, log_std = self._distribution(self._norm_obs(obs))
        if deterministic:
            return squash(mean, "clip")
        return squash(gaussian(mean, log_std.exp(), self.generator)[0], "clip")

    # --- learning -----------------------------------------------------------------------------
    def learn(
        self,
        envs: VectorEnv,
        total_steps: int,
        callback: Callback | None = None,
        reset: bool | None = None,
    ) -> None:
        """Train until ``num_steps >= total_steps``; one PPO update per full rollout.

        The partial rollout is part of :meth:`state_dict`, so every step is checkpointable.
        ``reset`` works as for the off-policy agents.
        """
        loop = self._env_loop(envs, reset)
        cfg = self.cfg
        while self.num_steps < total_steps:
            raw = torch.from_numpy(loop.obs)
            valid = torch.from_numpy(loop.live)  # the step's Transition.valid, known before it
            if cfg.normalize_obs:
                self.obs_rms.update(raw[valid])
            obs = self._norm_obs(raw)
            with torch.no_grad():
                mean, log_std = self._distribution(obs)
                actions, _ = gaussian(mean, log_std.exp(), self.generator)  # pre-clip: u
                log_probs = gaussian_log_prob(actions, mean, log_std)
                values = self._value(obs)
            step = loop.step(self.scaler.to_env(squash(actions, "clip")))
            rewards = torch.from_numpy(step.rewards)
            done = torch.from_numpy(step.terminated | step.truncated)
            if cfg.normalize_reward:
                rewards = self._scale_rewards(rewards, done, valid)
            # A time limit is not a terminal state: bootstrap r + γ V(s_final) for truncations.
            cut = torch.from_numpy(step.truncated & ~step.terminated) & valid
            if cut.any():
                with torch.no_grad():
                    final_obs = self._norm_obs(torch.from_numpy(step.next_obs[cut.numpy()]))
                    rewards = rewards.clone()
                    rewards[cut] += cfg.gamma * self._value(final_obs)
            self.rollout.add(
                obs=obs, actions=actions, log_probs=log_probs, values=values,
                rewards=rewards, dones=done.float(), valid=valid,
            )  # fmt: skip
            self.num_steps += raw.shape[0]
            metrics: dict[str, float] = {}
            if self.rollout.full:
                if cfg.anneal_lr:
                    self._anneal(total_steps)
                with torch.no_grad():
                    last_value = self._value(self._norm_obs(torch.from_numpy(loop.obs)))
                metrics = self._update(last_value)
                self.rollout.t = 0
            if callback is not None:
                info = LoopStep.of(self.num_steps, step, metrics, checkpointable=True)
                if callback(info) is False:
                    break

    def _anneal(self, total_steps: int) -> None:
        """Step size for the update of the rollout that ends at ``num_steps``: the rollout's
        start as a fraction of the budget, decayed linearly (a function of the step counter,
        so a resumed run anneals exactly as an uninterrupted one)."""
        start = self.num_steps - self.rollout.n_steps * self.num_envs
        lr = self.cfg.learning_rate * max(0.0, 1.0 - start / total_steps)
        for group in self.optim.param_groups:
            group["lr"] = lr

    def _update(self, last_value: torch.Tensor) -> dict[str, float]:
        """``n_epochs`` passes of minibatch gradient steps on the clipped PPO objective."""
        cfg, ro = self.cfg, self.rollout
        advantages, returns = ro.advantages(last_value, cfg.gamma, cfg.gae_lambda)
        keep = ro.valid.flatten()
        obs, actions = ro.obs.flatten(0, 1)[keep], ro.actions.flatten(0, 1)[keep]
        old_log_probs, old_values = ro.log_probs.flatten()[keep], ro.values.flatten()[keep]
        advantages, returns = advantages.flatten()[keep], returns.flatten()[keep]
        obs, actions, old_log_probs, old_values, advantages, returns = (  # the epochs' device
            t.to(self.device)
            for t in (obs, actions, old_log_probs, old_values, advantages, returns)
        )
        n_minibatches = max(1, len(obs) // cfg.batch_size)
        for _ in range(cfg.n_epochs):
            perm = torch.randperm(len(obs), generator=self.generator)
            for idx in torch.tensor_split(perm.to(self.device), n_minibatches):
                mean, log_std = self.model.distribution(obs[idx])
                log_probs = gaussian_log_prob(actions[idx], mean, log_std)
                ratio = torch.exp(log_probs - old_log_probs[idx])
                adv = advantages[idx]
                if cfg.normalize_advantage and len(idx) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                # Clipped surrogate: E[min(ρ A, clip(ρ, 1 ± ε) A)].
                clipped_ratio = ratio.clamp(1 - cfg.clip_range, 1 + cfg.clip_range)
                policy_loss = -torch.min(ratio * adv, clipped_ratio * adv).mean()
                values = self.model.value(obs[idx])
                value_loss = (values - returns[idx]).square()
                if cfg.clip_range_vf is not None:
                    delta = (values - old_values[idx]).clamp(-cfg.clip_range_vf, cfg.clip_range_vf)
                    value_loss = torch.max(
                        value_loss, (old_values[idx] + delta - returns[idx]).square()
                    )
                entropy = (log_std + 0.5 * math.log(2 * math.pi * math.e)).sum(-1).mean()
                loss = policy_loss + cfg.vf_coef * value_loss.mean() - cfg.ent_coef * entropy
                self.optim.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                self.optim.step()
        with torch.no_grad():
            clip_frac = ((ratio - 1).abs() > cfg.clip_range).float().mean()
        return {
            "policy_loss": float(policy_loss.detach()),
            "value_loss": float(value_loss.detach().mean()),
            "entropy": float(entropy.detach()),
            "clip_fraction": float(clip_frac),
        }

    # --- checkpoints and export ---------------------------------------------------------------
    def _components(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "optim": self.optim,
            "obs_rms": self.obs_rms,
            "ret_rms": self.ret_rms,
            "rollout": self.rollout,
        }

    def _extra_state(self, include_buffer: bool) -> dict[str, Any]:
        return {"returns": self.returns}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.returns = state["returns"].clone()

    def _policy_parts(self) -> tuple[nn.Sequential, dict[str, Any]]:
        norm = None
        if self.cfg.normalize_obs:
            norm = {
                "mean": self.obs_rms.mean.tolist(),
                "var": self.obs_rms.var.tolist(),
                "clip": OBS_CLIP,
            }
        net, how = self.model.policy_head()
        noise = noise_spec(NoiseKind.PRE, self.model.log_std.detach().exp().tolist())
        return net, {"squash": how, "noise": noise, "obs_norm": norm}
