"""The loop shared by DDPG, TD3 and SAC: act → step → store → update, with random warm-up.

Subclasses provide the exploration rule (``_explore``) and one gradient update (``_update``);
this module owns everything around them — component construction, the replay buffer,
Gymnasium autoreset handling (via :class:`~lab.algos.loop.EnvLoop`), counters and checkpoints.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn

from lab.algos.base import Agent, Callback, LoopStep, make_adam, seeded_build, target_copy
from lab.algos.buffers import Batch, ReplayBuffer
from lab.algos.components import DeterministicActorNet, check_components
from lab.algos.hparams import hparam
from lab.algos.loop import Transition
from lab.algos.networks import CriticEnsemble
from lab.algos.nstep import NStepWindow
from lab.algos.precision import UpdatePrecision


@dataclass
class OffPolicyConfig:
    """Hyper-parameters common to the off-policy agents. Defaults: Fujimoto et al. 2018 (TD3)
    and Haarnoja et al. 2018 (SAC), which agree on all of these — 256×256 ReLU networks, Adam
    3e-4, batch 256, γ 0.99, τ 0.005, a 1e6 buffer; ``learning_starts`` random-action steps
    come first (TD3: 10 000 for HalfCheetah/Ant). ``gradient_steps`` updates follow every
    vector step once warm-up is over. ``bf16`` runs the updates' hidden layers in bfloat16 on
    working copies of the float32 weights (:mod:`lab.algos.precision`; output heads, losses,
    optimiser and checkpoints stay float32) — faster on CPUs with AMX. ``n_step`` > 1 learns
    from n-step returns (:mod:`lab.algos.nstep`; 1 is the papers' one-step target)."""

    hidden: tuple[int, ...] = hparam((256, 256), gt=0)  # units per hidden layer
    learning_rate: float = hparam(3e-4, gt=0)
    buffer_size: int = hparam(1_000_000, gt=0)
    batch_size: int = hparam(256, gt=0)
    gamma: float = hparam(0.99, gt=0, le=1)
    tau: float = hparam(0.005, gt=0, le=1)  # 1: targets are copies
    learning_starts: int = hparam(10_000, ge=0)  # 0: no random warm-up
    gradient_steps: int = hparam(1, gt=0)
    bf16: bool = False
    n_step: int = hparam(1, ge=1, le=100)  # 1: the papers' one-step target


class OffPolicyAgent(Agent):
    """Base for replay-buffer agents. ``actor``, ``critic`` and ``buffer`` may be passed in;
    otherwise they are built from the config, seeded by ``seed``. Target networks are copies.
    Either way actor and critic are checked against their protocols (lab.algos.components).

    ``seeds=S`` builds the seed-batched core of a :class:`~lab.algos.seed_group.SeedGroup`:
    the same algorithm on networks of S seeds (``seeds`` in lab.algos.networks), whose
    ``_update`` takes minibatches ``[S, B, ...]`` and returns per-seed metrics ``[S]``. Such
    a core is driven by its group (which holds the seeds' buffers, envs and generators), not
    by ``learn``.
    """

    n_critics: int = 2
    actor_protocol: type = DeterministicActorNet  # what a passed-in actor must provide

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        num_envs: int = 1,
        seed: int = 0,
        actor: nn.Module | None = None,
        critic: nn.Module | None = None,
        buffer: ReplayBuffer | None = None,
        seeds: int | None = None,
        **hparams: Any,
    ) -> None:
        super().__init__(observation_space, action_space, num_envs=num_envs, seed=seed, **hparams)
        cfg = self.cfg
        if seeds is not None and seeds < 1:
            raise ValueError(f"seeds: must be >= 1, got {seeds}")
        self.seeds = seeds
        self.actor = actor or seeded_build(seed, self._make_actor)
        self.critic = critic or seeded_build(
            seed + 1,
            lambda: CriticEnsemble(self.obs_dim, self.act_dim, cfg.hidden, self.n_critics, seeds),
        )
        check_components(self.actor, self.critic, self.actor_protocol, self.obs_dim,
                         self.act_dim, self.n_critics, seeds=seeds)  # fmt: skip
        self.precision = UpdatePrecision(cfg.bf16)
        self.precision.prepare(self.actor, self.critic)  # their copies (the targets) follow
        self.critic_target = target_copy(self.critic)
        self.actor_optim = make_adam(self.actor, cfg.learning_rate)
        self.critic_optim = make_adam(self.critic, cfg.learning_rate)
        self.buffer = buffer or ReplayBuffer(self.obs_dim, self.act_dim, cfg.buffer_size, cfg.gamma)
        self.nstep = NStepWindow(cfg.n_step, cfg.gamma, num_envs) if cfg.n_step > 1 else None
        self.num_updates = 0

    @abstractmethod
    def _make_actor(self) -> nn.Module:
        """The default actor for this algorithm (of ``self.seeds`` seeds when not None)."""

    @abstractmethod
    def _explore(self, obs: torch.Tensor) -> torch.Tensor:
        """Exploratory normalised actions for the current observations (no gradient)."""

    @abstractmethod
    def _update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient update on ``batch``; returns detached scalar metrics (per seed, ``[S]``,
        for a seed-batched core: every reduction is over the trailing dimensions, so one code
        path serves ``[B, ...]`` and ``[S, B, ...]`` batches)."""

    def _on_episode_end(self, done: torch.Tensor) -> None:
        """Hook for per-episode state (exploration noise processes)."""

    def _on_envs_reset(self) -> None:
        """Transitions still in the n-step window belong to episodes the reset ended."""
        if self.nstep is not None:
            self.nstep.clear()

    def learn(
        self,
        envs: VectorEnv,
        total_steps: int,
        callback: Callback | None = None,
        reset: bool | None = None,
    ) -> None:
        """Train until ``num_steps >= total_steps``; see :class:`~lab.algos.base.LoopStep`.

        ``reset=None`` resets the envs unless they are the ones the last call stopped on;
        ``reset=False`` continues from the observation saved in a loaded checkpoint.
        """
        loop = self._env_loop(envs, reset)
        cfg = self.cfg
        while self.num_steps < total_steps:
            obs = torch.from_numpy(loop.obs)
            if self.num_steps < cfg.learning_starts:
                actions = torch.rand(obs.shape[0], self.act_dim, generator=self.generator) * 2 - 1
            else:
                with torch.no_grad():
                    actions = self._explore(obs.to(self.device)).cpu()
            step = loop.step(self.scaler.to_env(actions))
            self._store(obs, actions, step)
            self.num_steps += obs.shape[0]
            metrics: dict[str, float] = {}
            if self.num_steps >= cfg.learning_starts and len(self.buffer) >= cfg.batch_size:
                for _ in range(cfg.gradient_steps):
                    batch = self.buffer.sample(cfg.batch_size, self.generator)
                    batch = Batch(*(t.to(self.device) for t in batch))  # CPU: the same
                    with self.precision.compute():
                        out = self._update(batch)
                    self.num_updates += 1
                metrics = {k: float(v) for k, v in out.items()}
            done = step.terminated | step.truncated
            if done.any():
                self._on_episode_end(torch.from_numpy(done))
            if callback is not None:
                info = LoopStep.of(self.num_steps, step, metrics, checkpointable=True)
                if callback(info) is False:
                    break

    def _store(self, obs: torch.Tensor, actions: torch.Tensor, step: Transition) -> None:
        """Add the valid transitions (through the n-step window when ``n_step`` > 1);
        ``terminated`` (never ``truncated``) masks bootstrapping."""
        if self.nstep is not None:
            ready = self.nstep.add(step.valid, obs, actions, step.rewards, step.next_obs,
                                   step.terminated, step.truncated)  # fmt: skip
            if ready is not None:
                self.buffer.add(*ready)
            return
        fields = (
            obs,
            actions,
            torch.from_numpy(step.rewards),
            torch.from_numpy(step.next_obs),
            torch.from_numpy(step.terminated.astype(np.float32)),
        )
        if not step.valid.all():
            keep = torch.from_numpy(step.valid)
            fields = tuple(f[keep] for f in fields)
        self.buffer.add(*fields)

    def _act(self, obs: torch.Tensor, deterministic: bool) -> torch.Tensor:
        obs = obs.to(self.device)
        return (self.actor(obs) if deterministic else self._explore(obs)).cpu()

    def _policy_parts(self) -> tuple[nn.Sequential, dict[str, Any]]:
        net, squash = self.actor.policy_head()
        return net, {"squash": squash, "noise": self._policy_noise(), "obs_norm": None}

    @abstractmethod
    def _policy_noise(self) -> dict[str, Any]:
        """How the exported policy samples when asked to be stochastic."""

    def _components(self) -> dict[str, Any]:
        return {
            "actor": self.actor,
            "critic": self.critic,
            "critic_target": self.critic_target,
            "actor_optim": self.actor_optim,
            "critic_optim": self.critic_optim,
        }

    def _extra_state(self, include_buffer: bool) -> dict[str, Any]:
        extra: dict[str, Any] = {"num_updates": self.num_updates}
        if self.nstep is not None:
            extra["nstep"] = self.nstep.state_dict()
        if include_buffer:
            extra["buffer"] = self.buffer.state_dict()
        return extra

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.num_updates = int(state["num_updates"])
        if self.nstep is not None and "nstep" in state:
            self.nstep.load_state_dict(state["nstep"])
        if "buffer" in state:
            self.buffer.load_state_dict(state["buffer"])
