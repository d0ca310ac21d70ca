"""`PPOSeedGroup`: S seeds of one PPO experiment trained as one learner.

The off-policy `~lab.algos.seed_group.SeedGroup` runs the algorithm's own ``_update`` on
stacked minibatches: every seed takes one gradient step per update, in lockstep. PPO's update
does not keep that lockstep, so it has a group of its own (this module) rather than a
contorted SeedGroup:

* each seed's rollout has its own number of rows (NEXT_STEP autoreset steps are left out),
  hence its own number and sizes of minibatches: seed k's minibatch j is padded to the
  longest of the seeds' j-th minibatches and masked (:func:`~lab.algos.ppo.clipped_losses`
  takes every mean over a seed's own rows), and a seed with fewer minibatches sits out the
  last ones;
* with ``target_kl`` a seed stops its update at its own minibatch; from then on it sits out
  (its loss is masked to 0 and it takes no optimiser step) while the others go on;
* so seeds take different numbers of Adam steps, and Adam's bias correction needs each
  seed's own step count: :class:`SeedAdam` keeps one per seed and steps only the seeds told
  to, with the fused kernel of the stand-alone agent's `~lab.algos.optim.FusedAdam`;
* gradient clipping is per seed (each seed's norm over its own parameters).

Each seed is the algorithm it would be alone, to rounding: the group holds S ordinary `PPO`
agents (the *members*: rollout buffer, generator, observation and reward normalisers, the
running returns, env loop — all their own, stepped by the same methods PPO's ``learn`` uses),
draws every random number from seed k's generator in the order seed k alone draws it, and
runs the networks of all seeds as one seed-batched `~lab.algos.networks.GaussianActorCritic`
(``seeds=S``, one ``baddbmm`` per layer): the rollout's forward passes, and each minibatch's
forward and backward. Weights and Adam state live in the group; ``member(k)`` copies seed k's
part back, so its ``state_dict`` is an ordinary PPO checkpoint, and ``load_state_dict`` on
members before :meth:`PPOSeedGroup.stack` resumes the group. A seed fails or stops alone as
in SeedGroup (``failures[k]``; a NaN loss is a `NonFiniteLoss`); nothing is reduced across
seeds, so its numbers never reach the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn
from torch.autograd.graph import increment_version
from torch.optim.adam import adam

from lab.algos.base import Callback
from lab.algos.buffers import gae
from lab.algos.loop import EnvLoop
from lab.algos.networks import GaussianActorCritic
from lab.algos.ppo import (
    KL_STOP,
    PPO,
    Minibatch,
    approx_kl,
    clip_fraction,
    clipped_losses,
    sample_actions,
)
from lab.algos.seed_group import SeedCallbacks
from lab.algos.seeds import SeedRNG, View, seed_views

_METRICS = ("policy_loss", "value_loss", "entropy", "clip_fraction")


class SeedAdam:
    """Adam over S seeds' stacked parameters (leading dimension: seeds, or seed-major flat),
    with each seed's own step count, so a seed that skips steps keeps its own bias correction.
    ``step(seeds, group)`` updates only those seeds' slices, with one call of the fused kernel
    behind ``Adam(fused=True)`` (what a stand-alone PPO's FusedAdam runs), so a seed's update
    is its stand-alone one elementwise."""

    def __init__(self, params: Sequence[nn.Parameter], seeds: int) -> None:
        self.params, self.seeds = list(params), seeds
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self.steps = [[torch.zeros((), device=p.device) for _ in range(seeds)] for p in params]
        # Seed k's slices of the parameters and moments, made once (views: the kernel updates
        # them in place); only the gradients' are made per step (backward makes new ones).
        self._slices = [
            tuple([self._slice(t, k) for t in ts] for ts in (self.params, self.exp_avg,
                                                              self.exp_avg_sq))
            for k in range(seeds)
        ]  # fmt: skip

    def _slice(self, t: torch.Tensor, k: int) -> torch.Tensor:
        return t.detach().view(self.seeds, -1)[k]

    @torch.no_grad()
    def step(self, seeds: Sequence[int], group: dict[str, Any]) -> None:
        """One Adam step for ``seeds`` with the hyper-parameters of a stand-alone optimiser's
        param ``group`` (lr, betas, eps, weight decay)."""
        params, grads, exp_avgs, exp_avg_sqs, steps = [], [], [], [], []
        for k in seeds:
            p, m, v = self._slices[k]
            params += p
            exp_avgs += m
            exp_avg_sqs += v
            grads += [self._slice(q.grad, k) for q in self.params]  # type: ignore[arg-type]
            steps += [per_seed[k] for per_seed in self.steps]
        beta1, beta2 = group["betas"]
        adam(
            params, grads, exp_avgs, exp_avg_sqs, [], steps,
            fused=True, amsgrad=False, beta1=beta1, beta2=beta2, lr=group["lr"],
            weight_decay=group["weight_decay"], eps=group["eps"], maximize=group["maximize"],
        )  # fmt: skip
        increment_version(self.params)  # the fused kernel does not (see lab.algos.optim)

    def load_seed(self, k: int, views: list[tuple[nn.Parameter, nn.Parameter, View]],
                  single: torch.optim.Optimizer) -> None:  # fmt: skip
        """Seed k's state from its stand-alone optimiser ``single`` (none yet: step 0)."""
        state, index = single.state_dict()["state"], _index(single)
        for i, (big, small, view) in enumerate(views):
            assert big is self.params[i]
            s = state.get(index[id(small)], {})
            self.steps[i][k].fill_(float(s["step"]) if s else 0.0)
            for mine, key in ((self.exp_avg[i], "exp_avg"), (self.exp_avg_sq[i], "exp_avg_sq")):
                part = view(mine)  # seed k's block of the moment
                if s:
                    part.copy_(s[key])
                else:
                    part.zero_()

    def save_seed(self, k: int, views: list[tuple[nn.Parameter, nn.Parameter, View]],
                  single: torch.optim.Optimizer) -> None:  # fmt: skip
        """Seed k's state into its stand-alone optimiser ``single`` (left empty before its
        first step, as a stand-alone optimiser is)."""
        index, out = _index(single), {}
        for i, (_, small, view) in enumerate(views):
            if float(self.steps[i][k]) == 0:
                continue
            out[index[id(small)]] = {
                "step": self.steps[i][k].detach().clone().to(small.device),
                **{key: view(t).to(small.device, memory_format=torch.contiguous_format, copy=True)
                   for key, t in (("exp_avg", self.exp_avg[i]),
                                  ("exp_avg_sq", self.exp_avg_sq[i]))},
            }  # fmt: skip
        single.load_state_dict({"state": out, "param_groups": single.state_dict()["param_groups"]})


def _index(optim: torch.optim.Optimizer) -> dict[int, int]:
    """A one-group optimiser's state index of each parameter, by ``id``."""
    return {id(p): i for i, p in enumerate(optim.param_groups[0]["params"])}


class PPOSeedGroup(SeedCallbacks):
    """S seeds of one PPO experiment trained together; see the module. ``seeds`` are the
    members' seeds (each as ``PPO(..., seed=s)`` alone), the other arguments ``PPO``'s.
    ``member(k)`` is seed k's stand-alone agent, current."""

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        seeds: Sequence[int],
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        **hparams: Any,
    ) -> None:
        if "model" in hparams:
            raise ValueError("model: a PPOSeedGroup builds its seeds' networks itself")
        super().__init__(seeds)
        self.members: list[PPO] = [
            PPO(observation_space, action_space, num_envs=num_envs, seed=s, **hparams)
            for s in seeds
        ]
        m0 = self.members[0]
        self.cfg = cfg = m0.cfg
        self.device = torch.device(device)
        self.model = GaussianActorCritic(m0.obs_dim, m0.act_dim, cfg.hidden, cfg.log_std_init,
                                         seeds=len(seeds)).to(self.device)  # fmt: skip
        self.adam = SeedAdam(list(self.model.parameters()), len(seeds))
        self.generator = SeedRNG([m.generator for m in self.members])
        self.stack()

    # --- the members' state <-> the group -------------------------------------------------------

    def _views(self, k: int) -> list[tuple[nn.Parameter, nn.Parameter, View]]:
        return seed_views(self.model, self.members[k].model, k)

    def stack(self) -> None:
        """Copy every member's network and Adam state into the group: done when it is built;
        call it again after loading checkpoints or weights into members."""
        for k, member in enumerate(self.members):
            views = self._views(k)
            with torch.no_grad():
                for big, small, view in views:
                    view(big).copy_(small)
            self.adam.load_seed(k, views, member.optim)
        self._dirty = [False] * len(self)

    def member(self, k: int) -> PPO:
        """Seed k's stand-alone agent with its current weights and Adam state (copied out of
        the group if they changed since): checkpoint, evaluate or export it like any agent."""
        if self._dirty[k]:
            views = self._views(k)
            with torch.no_grad():
                for big, small, view in views:
                    small.copy_(view(big))
            self.adam.save_seed(k, views, self.members[k].optim)
            self._dirty[k] = False
        return self.members[k]

    # --- learning -------------------------------------------------------------------------------

    def learn(
        self,
        envs: Sequence[VectorEnv],
        total_steps: int,
        callbacks: Sequence[Callback | None] | None = None,
        reset: bool | None = None,
    ) -> None:
        """Train every running seed until its ``num_steps >= total_steps``; ``envs[k]`` and
        ``callbacks[k]`` are seed k's (as ``PPO.learn`` alone takes them, and ``reset``
        likewise). A seed stops alone (see the module); the call returns when all have."""
        callbacks = self._check_learn(envs, callbacks)
        loops = {k: m._env_loop(e, reset)
                 for k, (m, e) in enumerate(zip(self.members, envs, strict=True))
                 if self.running[k]}  # fmt: skip
        at = {(m.num_steps, m.rollout.t) for m, run in zip(self.members, self.running,
                                                            strict=True) if run}  # fmt: skip
        if len(at) > 1:
            raise ValueError(f"seeds: running members are at (step, rollout row) {sorted(at)}; "
                             "resume them one by one")  # fmt: skip
        cfg = self.cfg
        while live := [k for k, run in enumerate(self.running) if run]:
            lead = self.members[live[0]]
            if lead.num_steps >= total_steps:
                break
            obs, valid = self._zeros(), {}
            for k in live:
                obs[k], valid[k] = self.members[k]._observe(loops[k])
            with torch.no_grad():
                mean, log_std = self.model.distribution(obs.to(self.device))
                actions, log_probs = sample_actions(mean.cpu(), log_std.cpu(), self.generator)
                values = self._value(obs)
            steps, rewards, cuts = {}, {}, {}
            for k in live:
                steps[k], rewards[k], cuts[k] = self.members[k]._env_step(
                    loops[k], actions[k], valid[k]
                )
            if any(cuts[k].any() for k in live):  # one batched V(s_final) for every seed
                final = self._zeros()
                for k in live:
                    final[k, cuts[k]] = self.members[k]._final_obs(steps[k], cuts[k])
                with torch.no_grad():
                    v_final = self._value(final)
                for k in live:
                    rewards[k][cuts[k]] += cfg.gamma * v_final[k, cuts[k]]
            for k in live:
                self.members[k]._store(obs[k], actions[k], log_probs[k], values[k], rewards[k],
                                       steps[k], valid[k])  # fmt: skip
            metrics = self._rollout_end(live, loops, total_steps) if lead.rollout.full else {}
            for k in live:
                if self.running[k]:  # not failed in this step's update
                    self._call(k, callbacks[k], steps[k], metrics.get(k, {}))

    def _zeros(self) -> torch.Tensor:
        """A ``[S, N, obs]`` observation batch of zeros (a stopped seed's slot stays so)."""
        m = self.members[0]
        return torch.zeros(len(self), m.num_envs, m.obs_dim)

    def _value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.model.value(obs.to(self.device)).cpu()

    def _rollout_end(
        self, live: list[int], loops: dict[int, EnvLoop], total_steps: int
    ) -> dict[int, dict[str, float]]:
        """The update at the end of the seeds' rollouts, as ``PPO.learn`` makes it alone: the
        annealed step size, V of the observation after the rollout, the epochs."""
        if self.cfg.anneal_lr:
            for k in live:
                self.members[k]._anneal(total_steps)
        last = self._zeros()
        for k in live:
            last[k] = self.members[k]._norm_obs(torch.from_numpy(loops[k].obs))
        with torch.no_grad():
            last_value = self._value(last)
        metrics = self._update(live, last_value)
        for k in live:
            self.members[k].rollout.t = 0
        return metrics

    def _update(self, live: list[int], last_value: torch.Tensor) -> dict[int, dict[str, float]]:
        """``PPO._update`` of every seed in ``live`` at once, from the members' rollouts and
        ``last_value [S, N]``; per seed its metrics, as alone those of the last minibatch it
        computed (with target_kl: the one that stopped it). A seed whose metrics are not
        finite fails (and stops) here."""
        cfg, s = self.cfg, len(self)
        data, rows = self._rollout_rows(live, last_value)
        gens = {k: self.members[k].generator for k in live}
        sizes = {k: max(1, rows[k] // cfg.batch_size) for k in live}  # minibatches per epoch
        last = {key: torch.zeros(s, device=self.device) for key in _METRICS}
        seed_index = torch.arange(s, device=self.device)[:, None]
        active = list(live)  # the seeds still in their update: not stopped on target_kl
        for _ in range(cfg.n_epochs):
            splits = {k: torch.tensor_split(torch.randperm(rows[k], generator=gens[k]), sizes[k])
                      for k in active}  # fmt: skip
            for j in range(max((sizes[k] for k in active), default=0)):
                mine = {k: splits[k][j] for k in active if j < sizes[k]}
                if not mine:
                    break  # the seeds left in the epoch all stopped on target_kl
                width = max(len(idx) for idx in mine.values())
                index = torch.zeros(s, width, dtype=torch.long)
                mask = torch.zeros(s, width)
                for k, idx in mine.items():
                    index[k, : len(idx)], mask[k, : len(idx)] = idx, 1.0
                index, mask = index.to(self.device), mask.to(self.device)
                mb = Minibatch(*(t[seed_index, index] for t in data))
                out = clipped_losses(cfg, self.model, mb, mask)
                stepping = list(mine)
                if cfg.target_kl is not None:
                    kl = approx_kl(out, mask).tolist()
                    stepping = [k for k in mine if not kl[k] > KL_STOP * cfg.target_kl]
                    active = [k for k in active if k not in mine or k in stepping]
                seen = mask.any(-1)
                values = {"policy_loss": out.policy_loss, "value_loss": out.value_loss,
                          "entropy": out.entropy,
                          "clip_fraction": clip_fraction(out, cfg.clip_range, mask)}  # fmt: skip
                for key, v in values.items():
                    last[key] = torch.where(seen, v.detach(), last[key])
                if stepping:
                    self._step(out.loss, stepping)
            if not active:
                break
        self._dirty = [d or k in live for k, d in enumerate(self._dirty)]
        numbers = {key: v.cpu().tolist() for key, v in last.items()}
        return self._finite({k: {key: numbers[key][k] for key in _METRICS} for k in live})

    def _rollout_rows(
        self, live: list[int], last_value: torch.Tensor
    ) -> tuple[tuple[torch.Tensor, ...], dict[int, int]]:
        """The live seeds' rollout rows as ``PPO._update`` flattens them (GAE for all seeds in
        one recursion, the NEXT_STEP reset rows left out), each seed's padded with zeros to the
        longest: the fields of a `Minibatch`, ``[S, rows, ...]`` on the device; and per seed
        its number of rows."""
        cfg, ros = self.cfg, [self.members[k].rollout for k in live]

        def stacked(key: str) -> torch.Tensor:
            return torch.stack([getattr(r, key) for r in ros], 1)  # [T, L, N, ...]

        adv, ret = gae(stacked("rewards"), stacked("values"), stacked("dones"), last_value[live],
                       cfg.gamma, cfg.gae_lambda)  # fmt: skip
        keeps = {k: r.valid.flatten() for k, r in zip(live, ros, strict=True)}
        rows = {k: int(keep.sum()) for k, keep in keeps.items()}
        width = max(rows.values())
        per_seed = [(r.obs, r.actions, r.log_probs, r.values, adv[:, j], ret[:, j])
                    for j, r in enumerate(ros)]  # fmt: skip
        data = []
        for field, first in enumerate(per_seed[0]):
            out = torch.zeros(len(self), width, *first.shape[2:])
            for (k, keep), fields in zip(keeps.items(), per_seed, strict=True):
                out[k, : rows[k]] = fields[field].flatten(0, 1)[keep]
            data.append(out.to(self.device))
        return tuple(data), rows

    def _step(self, loss: torch.Tensor, seeds: list[int]) -> None:
        """Backward of the ``seeds``' losses (the others masked to 0), each seed's gradient
        clipped to ``max_grad_norm`` over its own parameters, and their Adam step alone."""
        take = torch.zeros(len(self), dtype=torch.bool)
        take[seeds] = True
        for p in self.adam.params:
            p.grad = None
        torch.where(take.to(loss.device), loss, 0.0).sum().backward()
        grads = [p.grad.view(len(self), -1) for p in self.adam.params]  # type: ignore[union-attr]
        norm = torch.stack([g.norm(dim=1) for g in grads]).norm(dim=0)  # [S], as clip_grad_norm_
        scale = (self.cfg.max_grad_norm / (norm + 1e-6)).clamp(max=1.0)[:, None]
        for g in grads:
            g.mul_(scale)
        self.adam.step(seeds, self.members[seeds[0]].optim.param_groups[0])

    def _retire(self, k: int) -> None:
        """Seed k stopped: its slot draws from a throwaway generator from now on."""
        self.generator.retire(k)
