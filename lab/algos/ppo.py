"""PPO — Proximal Policy Optimization, clipped objective (Schulman et al. 2017, arXiv:1707.06347).

Collects ``n_steps`` vector steps from all envs, computes GAE(λ) advantages, then runs
``n_epochs`` passes of minibatch updates on the clipped surrogate. Observations and rewards are
normalised with running statistics (as OpenAI Baselines' MuJoCo setup, VecNormalize); the
statistics are part of the checkpoint and of the exported policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn

from lab.algos.base import Agent, Callback, LoopStep, make_adam, seeded_build
from lab.algos.buffers import RolloutBuffer
from lab.algos.components import check_actor_critic
from lab.algos.hparams import hparam
from lab.algos.loop import EnvLoop, Transition
from lab.algos.networks import GaussianActorCritic
from lab.algos.normalize import RunningMeanStd
from lab.algos.sampling import NoiseKind, gaussian, noise_spec, squash
from lab.algos.seeds import SeedRNG

OBS_CLIP = 10.0  # normalised observations and rewards are clipped to ±10 (VecNormalize's value)
KL_STOP = 1.5  # an update stops where the KL estimate exceeds KL_STOP × target_kl (SB3's factor)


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
    wildly where a clipped action range makes σ = 1 mostly saturate. ``target_kl`` (None =
    off, the paper's) ends an update early: at the first minibatch whose approximate KL
    divergence from the rollout's policy, mean((ρ − 1) − log ρ), exceeds ``KL_STOP`` (1.5)
    × ``target_kl``, that minibatch takes no step and the remaining epochs are skipped (SB3's
    and Spinning Up's rule and estimator)."""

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
    target_kl: float | None = hparam(None, gt=0)  # None: every epoch runs


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, exp(log_std)²), summed over the action dimensions."""
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z.square() - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def sample_actions(
    mean: torch.Tensor, log_std: torch.Tensor, generator: torch.Generator | SeedRNG
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pre-clip actions u ~ N(mean, σ) and their log-probabilities (a `SeedRNG` draws each
    seed's slice of a ``[S, N, a]`` batch from that seed's generator)."""
    actions, _ = gaussian(mean, log_std.exp(), generator)
    return actions, gaussian_log_prob(actions, mean, log_std)


class Minibatch(NamedTuple):
    """Rollout rows of one minibatch: ``[B, ...]`` alone, ``[S, B, ...]`` for S seeds."""

    obs: torch.Tensor
    actions: torch.Tensor
    old_log_probs: torch.Tensor
    old_values: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor


class Losses(NamedTuple):
    """One minibatch's loss and its parts, per seed (0-dim alone, ``[S]`` batched), with the
    probability ratio ρ and log ρ of its rows for the clip fraction and the KL estimate."""

    loss: torch.Tensor
    policy_loss: torch.Tensor
    value_loss: torch.Tensor
    entropy: torch.Tensor
    ratio: torch.Tensor
    log_ratio: torch.Tensor


def masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Mean over the last dimension; with ``mask`` (1 for a row, 0 for padding) over the rows
    it marks (0 where it marks none)."""
    if mask is None:
        return x.mean(-1)
    return (x * mask).sum(-1) / mask.sum(-1).clamp(min=1)


def clipped_losses(
    cfg: PPOConfig, model: nn.Module, mb: Minibatch, mask: torch.Tensor | None = None
) -> Losses:
    """The clipped-surrogate PPO loss of a minibatch, the one implementation for one agent
    (``mask`` None) and for S seeds at once (``[S, B]`` rows padded to one length, ``mask`` 1
    on a seed's own rows): every mean is over a seed's own rows only, so each seed's loss is
    the one it has alone."""
    mean, log_std = model.distribution(mb.obs)
    log_ratio = gaussian_log_prob(mb.actions, mean, log_std) - mb.old_log_probs
    ratio = torch.exp(log_ratio)
    adv = mb.advantages
    if cfg.normalize_advantage:
        adv = _normalise(adv, mask)
    # Clipped surrogate: E[min(ρ A, clip(ρ, 1 ± ε) A)].
    clipped_ratio = ratio.clamp(1 - cfg.clip_range, 1 + cfg.clip_range)
    policy_loss = -masked_mean(torch.min(ratio * adv, clipped_ratio * adv), mask)
    values = model.value(mb.obs)
    value_loss = (values - mb.returns).square()
    if cfg.clip_range_vf is not None:
        delta = (values - mb.old_values).clamp(-cfg.clip_range_vf, cfg.clip_range_vf)
        value_loss = torch.max(value_loss, (mb.old_values + delta - mb.returns).square())
    value_loss = masked_mean(value_loss, mask)
    entropy = masked_mean((log_std + 0.5 * math.log(2 * math.pi * math.e)).sum(-1), mask)
    loss = policy_loss + cfg.vf_coef * value_loss - cfg.ent_coef * entropy
    return Losses(loss, policy_loss, value_loss, entropy, ratio, log_ratio)


def _normalise(adv: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Advantages standardised per minibatch (unbiased std), where it has more than one row."""
    if mask is None:
        return (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
    n = mask.sum(-1, keepdim=True)
    centred = adv - (adv * mask).sum(-1, keepdim=True) / n.clamp(min=1)
    std = ((centred.square() * mask).sum(-1, keepdim=True) / (n - 1).clamp(min=1)).sqrt()
    return torch.where(n > 1, centred / (std + 1e-8), adv)


@torch.no_grad()
def approx_kl(out: Losses, mask: torch.Tensor | None = None) -> torch.Tensor:
    """The KL estimate mean((ρ − 1) − log ρ) of a minibatch (Schulman's k3; SB3's)."""
    return masked_mean((out.ratio - 1) - out.log_ratio, mask)


@torch.no_grad()
def clip_fraction(out: Losses, clip_range: float, mask: torch.Tensor | None = None) -> torch.Tensor:
    """The fraction of a minibatch's rows whose ratio left 1 ± ``clip_range``."""
    return masked_mean(((out.ratio - 1).abs() > clip_range).float(), mask)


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
            obs, valid = self._observe(loop)
            with torch.no_grad():
                mean, log_std = self._distribution(obs)
                actions, log_probs = sample_actions(mean, log_std, self.generator)
                values = self._value(obs)
            step, rewards, cut = self._env_step(loop, actions, valid)
            if cut.any():
                with torch.no_grad():
                    rewards[cut] += cfg.gamma * self._value(self._final_obs(step, cut))
            self._store(obs, actions, log_probs, values, rewards, step, valid)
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

    # The steps of collection, shared with lab.algos.ppo_seeds (which runs the networks of S
    # seeds between them as one batched call).
    def _observe(self, loop: EnvLoop) -> tuple[torch.Tensor, torch.Tensor]:
        """The step's normalised observations and which envs are live (the step's
        Transition.valid, known before it); the live ones update the observation statistics."""
        raw = torch.from_numpy(loop.obs)
        valid = torch.from_numpy(loop.live)
        if self.cfg.normalize_obs:
            self.obs_rms.update(raw[valid])
        return self._norm_obs(raw), valid

    def _env_step(
        self, loop: EnvLoop, actions: torch.Tensor, valid: torch.Tensor
    ) -> tuple[Transition, torch.Tensor, torch.Tensor]:
        """Step the envs with pre-clip ``actions``: the transition, its rewards (scaled when
        ``normalize_reward``; a tensor of its own, for the bootstrap to add to) and where a
        time limit cut a live episode (the caller adds γ V(s_final) there: a time limit is
        not a terminal state)."""
        step = loop.step(self.scaler.to_env(squash(actions, "clip")))
        rewards = torch.from_numpy(step.rewards).clone()
        if self.cfg.normalize_reward:
            done = torch.from_numpy(step.terminated | step.truncated)
            rewards = self._scale_rewards(rewards, done, valid)
        cut = torch.from_numpy(step.truncated & ~step.terminated) & valid
        return step, rewards, cut

    def _final_obs(self, step: Transition, cut: torch.Tensor) -> torch.Tensor:
        """The normalised final observations of the episodes ``cut`` by a time limit."""
        return self._norm_obs(torch.from_numpy(step.next_obs[cut.numpy()]))

    def _store(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        log_probs: torch.Tensor,
        values: torch.Tensor,
        rewards: torch.Tensor,
        step: Transition,
        valid: torch.Tensor,
    ) -> None:
        """One vector step into the rollout; the step counter moves on."""
        done = torch.from_numpy(step.terminated | step.truncated)
        self.rollout.add(
            obs=obs, actions=actions, log_probs=log_probs, values=values,
            rewards=rewards, dones=done.float(), valid=valid,
        )  # fmt: skip
        self.num_steps += obs.shape[0]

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
        data = (obs, actions, old_log_probs, old_values, advantages, returns)
        n_minibatches = max(1, len(obs) // cfg.batch_size)
        stopped = False
        for _ in range(cfg.n_epochs):
            perm = torch.randperm(len(obs), generator=self.generator)
            for idx in torch.tensor_split(perm.to(self.device), n_minibatches):
                out = clipped_losses(cfg, self.model, Minibatch(*(t[idx] for t in data)))
                if cfg.target_kl is not None and float(approx_kl(out)) > KL_STOP * cfg.target_kl:
                    stopped = True  # this minibatch takes no step, and no later one runs
                    break
                self.optim.zero_grad(set_to_none=True)
                out.loss.backward()
                nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                self.optim.step()
            if stopped:
                break
        return {
            "policy_loss": float(out.policy_loss.detach()),
            "value_loss": float(out.value_loss.detach()),
            "entropy": float(out.entropy.detach()),
            "clip_fraction": float(clip_fraction(out, cfg.clip_range)),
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
