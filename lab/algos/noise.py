"""Exploration noise for the deterministic actors (DDPG, TD3), in normalised action units.

A noise object is called with the action batch shape and the agent's generator and returns an
additive perturbation; ``reset(mask)`` restarts the processes of envs whose episode ended.
"""

from __future__ import annotations

from typing import Any

import torch


class GaussianNoise:
    """Independent N(0, σ²) per step — TD3's exploration (Fujimoto et al. 2018, σ = 0.1);
    ``sigma`` may also be a CPU tensor of one σ per action dimension."""

    def __init__(self, sigma: float | torch.Tensor = 0.1) -> None:
        self.sigma = sigma

    @property
    def std(self) -> float | torch.Tensor:
        """Standard deviation of one perturbation."""
        return self.sigma

    def __call__(self, shape: torch.Size, generator: torch.Generator) -> torch.Tensor:
        return self.sigma * torch.randn(shape, generator=generator)

    def reset(self, mask: torch.Tensor) -> None:
        """Stateless: nothing to restart."""

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Stateless: nothing to restore."""


class OrnsteinUhlenbeckNoise:
    """Temporally correlated noise dx = θ(−x)dt + σ dW — the DDPG paper's choice
    (Lillicrap et al. 2016: θ = 0.15, σ = 0.2). One process per env, restarted at episode end.
    """

    def __init__(self, sigma: float = 0.2, theta: float = 0.15, dt: float = 1.0) -> None:
        self.sigma, self.theta, self.dt = sigma, theta, dt
        self.x: torch.Tensor | None = None

    @property
    def std(self) -> float:
        """Stationary standard deviation of the discretised process, σ√dt / √(θ dt (2 − θ dt))."""
        a = self.theta * self.dt
        return self.sigma * self.dt**0.5 / (a * (2 - a)) ** 0.5

    def __call__(self, shape: torch.Size, generator: torch.Generator) -> torch.Tensor:
        if self.x is None or self.x.shape != shape:
            self.x = torch.zeros(shape)
        dw = torch.randn(shape, generator=generator) * self.dt**0.5
        self.x = self.x - self.theta * self.x * self.dt + self.sigma * dw
        return self.x

    def reset(self, mask: torch.Tensor) -> None:
        if self.x is not None:
            self.x[mask] = 0.0

    def state_dict(self) -> dict[str, Any]:
        return {"x": None if self.x is None else self.x.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.x = None if state["x"] is None else state["x"].clone()
