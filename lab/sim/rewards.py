"""Rewards as weighted sums of named terms, with the presets from the thesis and its peers.

Each step the simulator measures every term below; the reward is Σ weight·term. A terminal
step (goal reached or collision) pays its terminal term only — the thesis formula
"r_goal if d_t < d_th; r_obstacle on collision; otherwise c·(d_{t−1} − d_t)" — so the shaping
terms are zero there. d_{t−1} is the goal distance at reset on an episode's first step (the
thesis never reset it and paid a spurious −58…−67 on every first step).

``path_progress`` is ``progress`` measured along the shortest collision-free path (around the
static obstacles; moving ones are ignored) instead of the straight line, so detours around a
wall are not punished. It is privileged training-time shaping — the observation stays mapless —
and costs a distance field per episode reset (``geodesic.py``), built only when its weight is
non-zero; otherwise the term reads 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

REWARD_TERMS: dict[str, str] = {
    "goal": "1 on the step the robot comes within goal_radius of the goal",
    "collision": "1 on the step the robot's footprint touches an obstacle or wall",
    "progress": "d_{t-1} - d_t: metres moved towards the goal this step",
    "path_progress": (
        "D_{t-1} - D_t: metres gained along the shortest path to the goal around static "
        "obstacles (moving ones ignored); 0 unless weighted"
    ),
    "time": "1 every non-terminal step (use a negative weight for a time penalty)",
    "proximity": "max(0, 1 - nearest beam range in m): 1 at contact, 0 beyond 1 m",
    "angular": "|ω| / ω_max: normalised turning rate",
    "forward": "v / v_max: normalised forward speed (negative when reversing)",
}
TERM_NAMES: tuple[str, ...] = tuple(REWARD_TERMS)

REWARD_PRESETS: dict[str, dict[str, float]] = {
    # the seed's formula with its sign fixed
    "thesis": {"goal": 100.0, "collision": -100.0, "progress": 30.0},
    # thesis §8.1: terminal rewards only
    "sparse": {"goal": 100.0, "collision": -100.0},
    # reiniscimurs/DRL-robot-navigation: v/2 − |ω|/2 − r3(min range)/2
    "cimurs": {
        "goal": 100.0,
        "collision": -100.0,
        "forward": 0.5,
        "angular": -0.5,
        "proximity": -0.5,
    },
    # the thesis slides' planned time penalty
    "progress_time": {"goal": 100.0, "collision": -100.0, "progress": 30.0, "time": -0.1},
    # this project's default: progress plus small penalties against the known failure modes
    # (standing still: time; spinning in place: angular; grazing obstacles: proximity)
    "default": {
        "goal": 100.0,
        "collision": -100.0,
        "progress": 30.0,
        "time": -0.05,
        "angular": -0.05,
        "proximity": -0.2,
    },
    # the default with progress measured along the shortest path (path_progress), so the
    # detour around a wall pays instead of costing (escape: policies spun or timed out in
    # front of the wall under plain progress)
    "geodesic": {
        "goal": 100.0,
        "collision": -100.0,
        "path_progress": 30.0,
        "time": -0.05,
        "angular": -0.05,
        "proximity": -0.2,
    },
}


@dataclass(frozen=True)
class RewardSpec:
    """Weights of the named reward terms (missing terms weigh 0)."""

    weights: Mapping[str, float]

    @classmethod
    def from_config(cls, config: str | Mapping[str, float] | RewardSpec) -> RewardSpec:
        """A preset name, a ``{term: weight}`` dict, or a RewardSpec."""
        if isinstance(config, RewardSpec):
            return config
        if isinstance(config, str):
            if config not in REWARD_PRESETS:
                raise ValueError(
                    f"reward: unknown preset {config!r}; presets: {sorted(REWARD_PRESETS)}"
                )
            return cls(dict(REWARD_PRESETS[config]))
        if not isinstance(config, Mapping):
            raise ValueError(f"reward: must be a preset name or a dict of weights, got {config!r}")
        weights: dict[str, float] = {}
        for name, value in config.items():
            if name not in REWARD_TERMS:
                raise ValueError(f"reward.{name}: unknown term; terms: {list(TERM_NAMES)}")
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not np.isfinite(value)
            ):
                raise ValueError(f"reward.{name}: must be a finite number, got {value!r}")
            weights[name] = float(value)
        return cls(weights)

    def vector(self) -> np.ndarray:
        """Weights in TERM_NAMES order, float64[T]."""
        return np.array([self.weights.get(n, 0.0) for n in TERM_NAMES], dtype=np.float64)
