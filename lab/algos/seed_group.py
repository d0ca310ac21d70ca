"""`SeedGroup`: S seeds of one off-policy experiment (DDPG, TD3, SAC) trained as one learner.

On a CPU an update of these small networks costs mostly fixed overhead (op dispatch, the
optimiser's Python), not arithmetic, so S seeds in one batched update cost far less than S
runs. The group holds S ordinary agents — the *members*, one per seed, each with its own replay
buffer, generator, exploration noise, n-step window and env loop — and one seed-batched *core*
of the same algorithm (``seeds=S``, :mod:`lab.algos.networks`): S actors, S critic ensembles
(``S·n`` members in one `EnsembleLinear` per layer), S targets, S temperatures, trained by the
algorithm's own ``_update`` on minibatches stacked to ``[S, B, ...]``, one ``baddbmm`` per
layer for all seeds.

Each seed is the algorithm it would be alone, to rounding: its minibatches come from its own
buffer with its own generator, every random number of its updates and exploration is drawn
from its generator in the same order as alone (:mod:`lab.algos.seeds`), its Adam moments are
elementwise its own, and its envs step with its own seeds. The weights and optimiser state
live in the core; ``member(k)`` copies seed k's part back into its agent first, so the member
is a complete stand-alone agent: its ``state_dict`` is an ordinary checkpoint (resumable and
evaluable without the group) and ``load_state_dict`` on members before :meth:`stack` resumes
the group.

A seed stops alone — its callback returned False or raised, or its losses became NaN or
infinite (``failures[k]`` says why) — and the others go on untouched: nothing is reduced
across seeds, so its slot in the batched update (which keeps computing, on zero batches with
throwaway generators, so its member stays as it stopped) never reaches the other seeds'
numbers.

Updates start at the first step at which every running seed's buffer holds a batch and the
warm-up is over: the step each seed starts at alone whenever ``learning_starts`` exceeds
``batch_size`` plus the episode resets of the warm-up (every recipe). PPO, whose epochs of
shuffled minibatches and per-seed KL early stops break this lockstep, batches in a group of
its own (`~lab.algos.ppo_seeds.PPOSeedGroup`); :func:`make_seed_group` builds either.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn

from lab.algos.base import Callback, LoopStep
from lab.algos.buffers import Batch, ReplayBuffer
from lab.algos.loop import EnvLoop
from lab.algos.offpolicy import OffPolicyAgent
from lab.algos.registry import ALGORITHMS
from lab.algos.seeds import SeedNoise, SeedRNG, View, seed_views

if TYPE_CHECKING:
    from lab.algos.ppo_seeds import PPOSeedGroup

log = logging.getLogger(__name__)

#: The algorithms a SeedGroup trains: the replay-buffer ones.
OFF_POLICY_ALGORITHMS = tuple(
    sorted(n for n, c in ALGORITHMS.items() if issubclass(c, OffPolicyAgent))
)
#: The algorithms ``make_seed_group`` trains batched: SeedGroup's and PPO (PPOSeedGroup).
BATCHED_ALGORITHMS = tuple(sorted((*OFF_POLICY_ALGORITHMS, "ppo")))


class NonFiniteLoss(ArithmeticError):
    """A seed's update metric became NaN or infinite: that seed stops."""

    def __init__(self, step: int, key: str, value: float) -> None:
        super().__init__(f"{key} became {value} at step {step}")
        self.step, self.key, self.value = step, key, value


class SeedCallbacks(ABC):
    """How a group of S seeds lets one seed stop alone — its callback returned False or
    raised, or its update's metrics are not finite (``failures[k]`` says why) — shared by
    SeedGroup and `~lab.algos.ppo_seeds.PPOSeedGroup`. A group provides ``members`` (the
    stand-alone agents), ``member(k)`` (seed k brought up to date) and ``_retire(k)`` (its
    slot stops touching seed k's own random state)."""

    members: Sequence[Any]

    def __init__(self, seeds: Sequence[int]) -> None:
        if not seeds:
            raise ValueError("seeds: give at least one seed")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds: must be distinct, got {list(seeds)}")
        self.seeds = list(seeds)
        self.running = [True] * len(seeds)
        self.failures: dict[int, BaseException] = {}
        self._dirty = [False] * len(seeds)

    def __len__(self) -> int:
        return len(self.seeds)

    @abstractmethod
    def member(self, k: int) -> Any:
        """Seed k's stand-alone agent, brought up to date from the group."""

    @abstractmethod
    def _retire(self, k: int) -> None:
        """Seed k stopped: from now on its slot must not touch seed k's own random state."""

    def _check_learn(
        self, envs: Sequence[Any], callbacks: Sequence[Callback | None] | None
    ) -> list[Callback | None]:
        """``learn``'s per-seed arguments checked: one vector env and one callback a seed."""
        if len(envs) != len(self):
            raise ValueError(f"envs: one vector env per seed ({len(self)}), got {len(envs)}")
        out = list(callbacks) if callbacks is not None else [None] * len(self)
        if len(out) != len(self):
            raise ValueError(f"callbacks: one per seed ({len(self)}), got {len(out)}")
        return out

    def _finite(self, metrics: dict[int, dict[str, float]]) -> dict[int, dict[str, float]]:
        """``metrics`` (per seed) as given; a seed with one that is not finite stops."""
        for k, values in metrics.items():
            bad = [(key, v) for key, v in values.items() if not math.isfinite(v)]
            if bad:
                self._stop(k, NonFiniteLoss(self.members[k].num_steps, *bad[0]))
                log.warning("seed %d: %s; it stops, the others go on", self.seeds[k],
                            self.failures[k])  # fmt: skip
        return metrics

    def _call(
        self, k: int, callback: Callback | None, step: Any, metrics: dict[str, float]
    ) -> None:
        """Hand seed k's step to its callback; it stops when that returns False or raises."""
        m = self.members[k]
        keep_going: bool | None = True
        if callback is not None:
            try:
                keep_going = callback(LoopStep.of(m.num_steps, step, metrics, checkpointable=True))
            except Exception as err:  # one seed's failure (its files, its eval) is its own
                self._stop(k, err)
                log.warning("seed %d: %s: %s; it stops, the others go on", self.seeds[k],
                            type(err).__name__, err)  # fmt: skip
                return
        if keep_going is False:
            self._stop(k)

    def _stop(self, k: int, failure: BaseException | None = None) -> None:
        """Seed k stops: its member is brought up to date and left alone from now on,
        ``failure`` recorded when given."""
        self.member(k)
        self.running[k] = False
        if failure is not None:
            self.failures[k] = failure
        self._retire(k)


class SeedGroup(SeedCallbacks):
    """S seeds of algorithm ``name`` (DDPG, TD3 or SAC) trained together; see the module.

    ``seeds`` are the members' seeds (each as ``make_agent(..., seed=s)`` alone); the other
    arguments are ``make_agent``'s. ``member(k)`` is seed k's stand-alone agent, current.
    """

    def __init__(
        self,
        name: str,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        seeds: Sequence[int],
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        **hparams: Any,
    ) -> None:
        if name not in OFF_POLICY_ALGORITHMS:
            raise ValueError(f"algorithm: SeedGroup trains {', '.join(OFF_POLICY_ALGORITHMS)} "
                             f"(PPO: PPOSeedGroup), got {name!r}")  # fmt: skip
        cls = ALGORITHMS[name]
        super().__init__(seeds)
        self.members: list[OffPolicyAgent] = [
            cls(observation_space, action_space, num_envs=num_envs, seed=s, **hparams)
            for s in seeds
        ]
        m0 = self.members[0]
        self.core: OffPolicyAgent = cls(
            observation_space, action_space, num_envs=num_envs, seed=seeds[0],
            buffer=ReplayBuffer(m0.obs_dim, m0.act_dim, 1), seeds=len(seeds), **hparams,
        ).to(device)  # fmt: skip
        self.core.generator = SeedRNG([m.generator for m in self.members])  # type: ignore[assignment]
        if hasattr(m0, "noise"):
            self.core.noise = SeedNoise([m.noise for m in self.members])  # type: ignore[attr-defined]
        self.stack()

    # --- the members' state <-> the core ------------------------------------------------------

    def _views(self, k: int) -> dict[int, tuple[torch.Tensor, torch.Tensor, View]]:
        """Seed k's view of every core parameter, by ``id``: (core param, member param, view)."""
        core, member = self.core._components(), self.members[k]._components()
        views = {}
        for key, part in core.items():
            if isinstance(part, nn.Module):
                for big, small, view in seed_views(part, member[key], k):
                    views[id(big)] = (big, small, view)
        return views

    def _optimisers(self, k: int) -> list[tuple[torch.optim.Optimizer, torch.optim.Optimizer]]:
        """(core optimiser, seed k's optimiser) pairs."""
        core, member = self.core._components(), self.members[k]._components()
        return [(opt, member[key]) for key, opt in core.items()
                if isinstance(opt, torch.optim.Optimizer)]  # fmt: skip

    def stack(self) -> None:
        """Copy every member's networks and optimiser state into the core: done when the group
        is built; call it again after loading checkpoints or weights into members. Members
        must agree on their update count (Adam's step count is shared)."""
        updates = {m.num_updates for m in self.members}
        if len(updates) != 1:
            raise ValueError(f"seeds: members are at {sorted(updates)} updates; "
                             "resume them one by one")  # fmt: skip
        self.core.num_updates = updates.pop()
        views = [self._views(k) for k in range(len(self))]
        with torch.no_grad():
            for per_seed in views:
                for big, small, view in per_seed.values():
                    view(big).copy_(small)
        for i, (optim, _) in enumerate(self._optimisers(0)):
            singles = [self._optimisers(k)[i][1] for k in range(len(self))]
            _stack_adam(optim, singles, views)
        self._dirty = [False] * len(self)

    def member(self, k: int) -> OffPolicyAgent:
        """Seed k's stand-alone agent with its current weights and optimiser state (copied out
        of the core if it changed since): checkpoint, evaluate or export it like any agent."""
        if self._dirty[k]:
            views = self._views(k)
            with torch.no_grad():
                for big, small, view in views.values():
                    small.copy_(view(big))
            for optim, single in self._optimisers(k):
                _unstack_adam(optim, single, views)
            self.members[k].num_updates = self.core.num_updates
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
        ``callbacks[k]`` are seed k's (as its ``learn`` alone would take them, and ``reset``
        likewise). A seed stops alone (see the module); the call returns when all have."""
        callbacks = self._check_learn(envs, callbacks)
        loops = [m._env_loop(e, reset) if run else None
                 for m, e, run in zip(self.members, envs, self.running, strict=True)]  # fmt: skip
        core, cfg = self.core, self.core.cfg
        counts = {m.num_steps for m, run in zip(self.members, self.running, strict=True) if run}
        if len(counts) > 1:
            raise ValueError(f"seeds: running members are at steps {sorted(counts)}; "
                             "resume them one by one")  # fmt: skip
        while live := [k for k, run in enumerate(self.running) if run]:
            lead = self.members[live[0]]
            if lead.num_steps >= total_steps:
                break
            obs = torch.stack([torch.from_numpy(self._obs(loops, k)) for k in range(len(self))])
            if lead.num_steps < cfg.learning_starts:
                actions = torch.stack([torch.rand(obs.shape[1], core.act_dim, generator=g)
                                       for g in core.generator.generators]) * 2 - 1  # fmt: skip
            else:
                with torch.no_grad():
                    actions = core._explore(obs.to(core.device)).cpu()
            steps = {}
            for k in live:
                m = self.members[k]
                steps[k] = loops[k].step(m.scaler.to_env(actions[k]))
                m._store(obs[k], actions[k], steps[k])
                m.num_steps += obs.shape[1]
            metrics = self._maybe_update(live) if self._update_due(live) else {}
            for k in live:
                done = steps[k].terminated | steps[k].truncated
                if done.any():
                    self.members[k]._on_episode_end(torch.from_numpy(done))
            for k in live:
                if not self.running[k]:
                    continue  # failed in this step's update
                self._call(k, callbacks[k], steps[k], metrics.get(k, {}))

    def _obs(self, loops: list[EnvLoop | None], k: int) -> np.ndarray:
        """Seed k's current observation; zeros for a stopped seed (its action is not used)."""
        loop = loops[k]
        if loop is None or not self.running[k]:
            m = self.members[k]
            return np.zeros((m.num_envs, m.obs_dim), np.float32)
        return loop.obs

    def _update_due(self, live: list[int]) -> bool:
        cfg = self.core.cfg
        lead = self.members[live[0]]
        return lead.num_steps >= cfg.learning_starts and all(
            len(self.members[k].buffer) >= cfg.batch_size for k in live
        )

    def _maybe_update(self, live: list[int]) -> dict[int, dict[str, float]]:
        """``gradient_steps`` batched updates; per running seed its last update's metrics. A
        seed whose metrics are not finite fails (and stops) here."""
        core, cfg = self.core, self.core.cfg
        for _ in range(cfg.gradient_steps):
            batches = [self._batch(k) for k in range(len(self))]
            batch = Batch(*(torch.stack(f).to(core.device) for f in zip(*batches, strict=True)))
            with core.precision.compute():
                out = core._update(batch)
            core.num_updates += 1
        self._dirty = list(self.running)  # a stopped seed's member stays as it stopped
        values = {key: v.detach().cpu() for key, v in out.items()}
        return self._finite({k: {key: float(v[k]) for key, v in values.items()} for k in live})

    def _batch(self, k: int) -> Batch:
        """Seed k's minibatch from its buffer and generator; zeros for a stopped seed."""
        m, cfg = self.members[k], self.core.cfg
        if self.running[k]:
            return m.buffer.sample(cfg.batch_size, m.generator)
        b = cfg.batch_size
        zeros = torch.zeros
        return Batch(zeros(b, m.obs_dim), zeros(b, m.act_dim), zeros(b), zeros(b, m.obs_dim),
                     zeros(b), zeros(b))  # fmt: skip

    def _retire(self, k: int) -> None:
        """Seed k stopped: its slot in the core draws throwaway random numbers (and uses a copy
        of its noise), so its own generator and noise state stay where it stopped."""
        self.core.generator.retire(k)
        if isinstance(getattr(self.core, "noise", None), SeedNoise):
            self.core.noise.retire(k)


def make_seed_group(
    name: str,
    observation_space: spaces.Box,
    action_space: spaces.Box,
    *,
    seeds: Sequence[int],
    num_envs: int = 1,
    device: str | torch.device = "cpu",
    **hparams: Any,
) -> SeedGroup | PPOSeedGroup:
    """The group that trains S seeds of algorithm ``name`` batched (one of
    ``BATCHED_ALGORITHMS``): a SeedGroup, or for PPO a PPOSeedGroup."""
    if name == "ppo":
        from lab.algos.ppo_seeds import PPOSeedGroup  # it builds on this module

        return PPOSeedGroup(observation_space, action_space, seeds=seeds, num_envs=num_envs,
                            device=device, **hparams)  # fmt: skip
    return SeedGroup(name, observation_space, action_space, seeds=seeds, num_envs=num_envs,
                     device=device, **hparams)  # fmt: skip


def _stack_adam(
    optim: torch.optim.Optimizer,
    singles: list[torch.optim.Optimizer],
    views: list[dict[int, tuple[torch.Tensor, torch.Tensor, View]]],
) -> None:
    """Load the seeds' Adam states (``singles[k]``, over the members' parameters) into the core
    optimiser ``optim`` through the seed views: moments elementwise, the step count shared."""
    states = [s.state_dict()["state"] for s in singles]
    if not any(states):
        return
    if not all(states):
        raise ValueError("seeds: some members have optimiser state and some have none")
    new: dict[int, dict[str, torch.Tensor]] = {}
    for i, big in enumerate(optim.param_groups[0]["params"]):
        steps = {float(s[i]["step"]) for s in states}
        if len(steps) != 1:
            raise ValueError(f"seeds: members' optimisers are at steps {sorted(steps)}")
        new[i] = {"step": states[0][i]["step"].clone()}
        for moment in ("exp_avg", "exp_avg_sq"):
            new[i][moment] = torch.zeros_like(big)
            for k, state in enumerate(states):
                views[k][id(big)][2](new[i][moment]).copy_(state[i][moment])
    optim.load_state_dict({"state": new, "param_groups": optim.state_dict()["param_groups"]})


def _unstack_adam(
    optim: torch.optim.Optimizer,
    single: torch.optim.Optimizer,
    views: dict[int, tuple[torch.Tensor, torch.Tensor, View]],
) -> None:
    """Seed k's part of the core optimiser's state into its own optimiser ``single``."""
    state = optim.state_dict()["state"]
    params = optim.param_groups[0]["params"]
    out = {}
    for i, big in enumerate(params):
        if i not in state:
            continue
        view = views[id(big)][2]
        out[i] = {"step": state[i]["step"].clone()}
        for moment in ("exp_avg", "exp_avg_sq"):
            out[i][moment] = view(state[i][moment]).clone(memory_format=torch.contiguous_format)
    single.load_state_dict({"state": out, "param_groups": single.state_dict()["param_groups"]})
