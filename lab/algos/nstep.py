"""n-step returns for the replay agents: each env's one-step transitions become n-step ones.

A transition leaves the window as (s_t, a_t, R, s_{t+m}, terminated, γ^m) with
R = Σ_{k<m} γ^k r_{t+k}, so the critic target becomes y = R + γ^m (1 − terminated) Q'(s_{t+m}, ·)
— m = n, or fewer where the episode ends (terminated or truncated) inside the window, which then
flushes. The rewards come from the behaviour policy and are not corrected for it, as in Rainbow
(Hessel et al. 2018), D4PG (Barth-Maron et al. 2018) and DrQ-v2 (Yarats et al. 2021): the bias
is small for small n and the terminal and shaping rewards reach the critic n times faster.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class NStepWindow:
    """Per-env windows of the last < n one-step transitions not yet emitted."""

    def __init__(self, n: int, gamma: float, num_envs: int) -> None:
        if n < 1:
            raise ValueError(f"n_step: must be >= 1, got {n}")
        self.n, self.gamma = n, gamma
        self.pending: list[list[tuple[torch.Tensor, torch.Tensor, float]]] = [
            [] for _ in range(num_envs)
        ]

    def clear(self) -> None:
        """Forget the pending transitions (the envs were reset: their episodes are gone)."""
        for window in self.pending:
            window.clear()

    def add(
        self,
        valid: np.ndarray,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> tuple[torch.Tensor, ...] | None:
        """Take one vector step; return the n-step transitions it completes as
        (obs, actions, returns, next_obs, terminated, discount), or None if there are none."""
        out: list[tuple[Any, ...]] = []
        for e in np.flatnonzero(valid):  # copies: a vector env may reuse its arrays next step
            window = self.pending[e]
            window.append((obs[e].clone(), actions[e].clone(), float(rewards[e])))
            if terminated[e] or truncated[e]:
                while window:
                    out.append(self._emit(window, next_obs[e].copy(), bool(terminated[e])))
            elif len(window) == self.n:
                out.append(self._emit(window, next_obs[e].copy(), False))
        if not out:
            return None
        o, a, ret, nxt, term, disc = zip(*out, strict=True)
        return (
            torch.stack(o),
            torch.stack(a),
            torch.tensor(ret, dtype=torch.float32),
            torch.from_numpy(np.stack(nxt)),
            torch.tensor(term, dtype=torch.float32),
            torch.tensor(disc, dtype=torch.float32),
        )

    def _emit(
        self, window: list[tuple[torch.Tensor, torch.Tensor, float]], next_obs: Any, term: bool
    ) -> tuple[Any, ...]:
        """The oldest pending transition as an n-step one ending in ``next_obs`` (popped)."""
        ret = sum(self.gamma**k * r for k, (_, _, r) in enumerate(window))
        obs, action, _ = window.pop(0)
        return obs, action, ret, next_obs, term, self.gamma ** (len(window) + 1)

    def state_dict(self) -> dict[str, Any]:
        return {
            "pending": [
                [[o.clone(), a.clone(), torch.tensor(r, dtype=torch.float64)] for o, a, r in w]
                for w in self.pending
            ]
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if len(state["pending"]) != len(self.pending):
            raise ValueError(
                f"n-step window holds {len(state['pending'])} envs, the agent has "
                f"{len(self.pending)}"
            )
        self.pending = [
            [(o.clone(), a.clone(), float(r)) for o, a, r in window] for window in state["pending"]
        ]
