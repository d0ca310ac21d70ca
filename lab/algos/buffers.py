"""Experience storage: a pre-allocated tensor replay buffer and PPO's rollout buffer."""

from __future__ import annotations

from typing import Any, NamedTuple

import torch


class Batch(NamedTuple):
    """A minibatch of transitions; ``terminated`` is 1.0 where the episode truly ended and
    ``discount`` is γ^m for a transition of m steps (γ for one step; see lab.algos.nstep)."""

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    discount: torch.Tensor


class ReplayBuffer:
    """A circular buffer of transitions held in pre-allocated float32 tensors.

    ``torch.empty`` reserves the memory lazily, so a 1e6-transition buffer only costs what is
    written. Sampling draws indices with the caller's ``torch.Generator`` (reproducible), and
    stores no Python objects per step. ``gamma`` is the discount of a one-step transition: what
    ``add`` stores when it is given none, and what a buffer saved before per-transition
    discounts (n-step returns) loads with.
    """

    def __init__(
        self, obs_dim: int, act_dim: int, capacity: int = 1_000_000, gamma: float = 0.99
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity: must be >= 1, got {capacity}")
        self.capacity = capacity
        self.obs = torch.empty(capacity, obs_dim)
        self.next_obs = torch.empty(capacity, obs_dim)
        self.actions = torch.empty(capacity, act_dim)
        self.rewards = torch.empty(capacity)
        self.terminated = torch.empty(capacity)
        self.discount = torch.empty(capacity)
        self.gamma = gamma
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        discount: torch.Tensor | None = None,
    ) -> None:
        """Append ``n`` transitions (leading dimension ``n``), overwriting the oldest;
        ``discount`` None: one-step transitions (γ)."""
        n = obs.shape[0]
        idx = (self.pos + torch.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards
        self.next_obs[idx] = next_obs
        self.terminated[idx] = terminated
        self.discount[idx] = self.gamma if discount is None else discount
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement."""
        idx = torch.randint(0, self.size, (batch_size,), generator=generator)
        return Batch(
            self.obs[idx],
            self.actions[idx],
            self.rewards[idx],
            self.next_obs[idx],
            self.terminated[idx],
            self.discount[idx],
        )

    def state_dict(self) -> dict[str, Any]:
        """The stored transitions in insertion order-preserving layout (tensors and ints)."""
        n = self.size
        return {
            "obs": self.obs[:n].clone(),
            "next_obs": self.next_obs[:n].clone(),
            "actions": self.actions[:n].clone(),
            "rewards": self.rewards[:n].clone(),
            "terminated": self.terminated[:n].clone(),
            "discount": self.discount[:n].clone(),
            "pos": self.pos,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = state["obs"].shape[0]
        if n > self.capacity:
            raise ValueError(f"buffer state holds {n} transitions, capacity is {self.capacity}")
        for key in ("obs", "next_obs", "actions", "rewards", "terminated"):
            getattr(self, key)[:n] = state[key]
        self.discount[:n] = state.get("discount", self.gamma)
        self.size, self.pos = n, int(state["pos"])


class RolloutBuffer:
    """PPO's fixed-length rollout of ``n_steps`` vector steps × ``num_envs`` envs.

    ``valid`` marks real transitions: under Gymnasium's NEXT_STEP autoreset, the step after an
    episode end only resets that env, and its entry must not enter the loss.
    """

    def __init__(self, n_steps: int, num_envs: int, obs_dim: int, act_dim: int) -> None:
        self.n_steps = n_steps
        shape = (n_steps, num_envs)
        self.obs = torch.zeros(*shape, obs_dim)
        self.actions = torch.zeros(*shape, act_dim)
        self.log_probs = torch.zeros(shape)
        self.values = torch.zeros(shape)
        self.rewards = torch.zeros(shape)
        self.dones = torch.zeros(shape)
        self.valid = torch.zeros(shape, dtype=torch.bool)
        self.t = 0

    @property
    def full(self) -> bool:
        return self.t == self.n_steps

    def add(self, **fields: torch.Tensor) -> None:
        """Store one vector step: obs, actions, log_probs, values, rewards, dones, valid."""
        for key, value in fields.items():
            getattr(self, key)[self.t] = value
        self.t += 1

    _FIELDS = ("obs", "actions", "log_probs", "values", "rewards", "dones", "valid")

    def state_dict(self) -> dict[str, Any]:
        """The part of the rollout collected so far."""
        return {"t": self.t, **{k: getattr(self, k)[: self.t].clone() for k in self._FIELDS}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.t = int(state["t"])
        for key in self._FIELDS:
            getattr(self, key)[: self.t] = state[key]

    def advantages(
        self, last_value: torch.Tensor, gamma: float, lam: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Generalised advantage estimates and returns of the rollout (:func:`gae`)."""
        return gae(self.rewards, self.values, self.dones, last_value, gamma, lam)


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    last_value: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimates and returns (Schulman et al. 2016) of ``[T, ...]``
    rollout tensors, ``last_value`` the value after the last step (``[...]``: one rollout's
    envs, or S seeds' rollouts stacked as ``[T, S, N]``, one recursion for all).

    ``dones[t]`` ends the recursion at an episode end; a time-limit truncation has already
    been bootstrapped into ``rewards[t]`` by the collector, so it too ends the recursion.
    """
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(last_value)
    next_value = last_value
    for t in reversed(range(rewards.shape[0])):
        not_done = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_value * not_done - values[t]
        running = delta + gamma * lam * not_done * running
        adv[t] = running
        next_value = values[t]
    return adv, adv + values
