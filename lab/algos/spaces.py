"""Action-space plumbing: checking Box spaces and mapping [-1, 1] actions to env bounds."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces


def box_dims(observation_space: spaces.Space, action_space: spaces.Space) -> tuple[int, int]:
    """Flat observation and action sizes; raises ``ValueError`` unless both are usable Boxes."""
    for name, space in (("observation_space", observation_space), ("action_space", action_space)):
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"{name}: need a 1-D gymnasium Box, got {space}")
    if not (np.isfinite(action_space.low).all() and np.isfinite(action_space.high).all()):
        raise ValueError(f"action_space: bounds must be finite, got {action_space}")
    return int(observation_space.shape[0]), int(action_space.shape[0])


class ActionScaler:
    """Affine map between the networks' action space [-1, 1]^d and the env's [low, high]."""

    def __init__(self, action_space: spaces.Box) -> None:
        low = torch.as_tensor(action_space.low, dtype=torch.float32)
        high = torch.as_tensor(action_space.high, dtype=torch.float32)
        self.center = (high + low) / 2
        self.half_range = (high - low) / 2

    def to_env(self, normalised: torch.Tensor) -> np.ndarray:
        """Normalised actions (any batch shape) to float32 numpy actions within the bounds."""
        return (self.center + self.half_range * normalised).numpy().astype(np.float32)
