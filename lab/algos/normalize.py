"""Running mean/variance statistics, for PPO's observation and reward normalisation."""

from __future__ import annotations

from typing import Any

import torch


class RunningMeanStd:
    """Streaming mean and variance (Chan et al.'s parallel update), float64 for stability."""

    def __init__(self, shape: tuple[int, ...] = ()) -> None:
        self.mean = torch.zeros(shape, dtype=torch.float64)
        self.var = torch.ones(shape, dtype=torch.float64)
        self.count = 1e-4

    def update(self, x: torch.Tensor) -> None:
        """Fold a batch ``[n, *shape]`` into the statistics."""
        if x.shape[0] == 0:
            return
        x = x.double()
        b_mean, b_var, b_n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, total = b_mean - self.mean, self.count + b_n
        self.mean = self.mean + delta * b_n / total
        m2 = self.var * self.count + b_var * b_n + delta.square() * self.count * b_n / total
        self.var, self.count = m2 / total, total

    def normalize(self, x: torch.Tensor, clip: float = 10.0) -> torch.Tensor:
        """(x − mean) / √(var + 1e-8), clipped to ±clip, as float32."""
        z = (x - self.mean.float()) / torch.sqrt(self.var.float() + 1e-8)
        return z.clamp(-clip, clip)

    def state_dict(self) -> dict[str, Any]:
        return {"mean": self.mean.clone(), "var": self.var.clone(), "count": self.count}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.mean, self.var = state["mean"].clone(), state["var"].clone()
        self.count = float(state["count"])
