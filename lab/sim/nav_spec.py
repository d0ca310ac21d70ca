"""`NavSpec`: every setting of the navigation env but its world — the one place their defaults
live.

``NavEnv`` and ``NavVecEnv`` take these settings as keyword arguments whose defaults are
`DEFAULT_SPEC`'s, and keep the spec they were built with (``env.nav_spec``); lab.server's
``ExperimentConfig.nav_spec()`` produces one (its tables' defaults are read from here too), and
the UI's player draws the goal disc, the LiDAR limits and its clock from the spec of the env it
drives. ``kwargs()`` is the spec as env keyword arguments (``ExperimentConfig.env_kwargs()``).
Values are checked where they are used (``build_sim``: the robot, LiDAR, reward and episode
settings each raise a ValueError naming the argument).

``shortest_path`` (plan the optimal path each reset, for SPL) is not part of the spec: it
measures episodes without changing them, and each user decides it (training does not plan).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from lab.sim.core import BatchSim
from lab.sim.lidar import LidarSpec
from lab.sim.observation import GOAL_RANGE, OBS_VERSION
from lab.sim.rewards import RewardSpec
from lab.sim.robot import RobotSpec, resolve_robot


@dataclass(frozen=True)
class NavSpec:
    """The navigation env's settings (see ``NavEnv``'s Arguments for their meaning)."""

    robot: str | RobotSpec = "burger"
    allow_reverse: bool = False
    lidar_beams: int = 36
    lidar_fov: float = 2.0 * math.pi  # rad
    lidar_range: tuple[float, float] = (0.12, 3.5)  # m, (min, max)
    lidar_noise_std: float = 0.0  # m
    reward: str | Mapping[str, float] | RewardSpec = "default"
    max_episode_steps: int | None = 500  # None: no limit
    dt: float = 0.1  # s, the control period
    goal_radius: float = 0.3  # m
    previous_action: bool = True
    obs_version: int = OBS_VERSION
    goal_range: float = GOAL_RANGE  # m, observation version 2's goal-distance scale
    speed_error: float = 0.0  # fraction: driven v, ω = command × U[1 − e, 1 + e] each step
    randomize_perturbations: bool = False  # each episode draws σ ~ U[0, noise], e ~ U[0, error]
    previous_scan: bool = False  # append the previous step's scan to the observation

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> NavSpec:
        """A spec from env keyword arguments (missing ones take the defaults); an unknown key
        is a ValueError naming it."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown env setting (allowed: {', '.join(names)})")
        return cls(**kwargs)

    def kwargs(self) -> dict[str, Any]:
        """The spec as NavEnv / NavVecEnv keyword arguments."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self, **changes: Any) -> NavSpec:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)

    @property
    def range_limits(self) -> tuple[float, float]:
        """The LiDAR's (min, max) range in metres, as floats."""
        low, high = self.lidar_range
        return float(low), float(high)

    def build_sim(self, num_envs: int, shortest_path: bool) -> BatchSim:
        """The batch simulator of ``num_envs`` envs of this spec (both envs wrap one)."""
        if not isinstance(self.lidar_range, tuple | list) or len(self.lidar_range) != 2:
            raise ValueError(f"lidar_range: must be (min, max) in metres, got {self.lidar_range!r}")
        lidar = LidarSpec(
            int(self.lidar_beams),
            float(self.lidar_fov),
            *self.range_limits,
            self.lidar_noise_std,  # LidarSpec checks its type too (True is not 1 m)
        )
        return BatchSim(
            num_envs,
            resolve_robot(self.robot, self.allow_reverse),
            lidar,
            RewardSpec.from_config(self.reward),
            float(self.dt),
            float(self.goal_radius),
            self.max_episode_steps,
            shortest_path,
            self.previous_action,
            self.obs_version,
            self.goal_range,
            self.speed_error,
            self.randomize_perturbations,
            self.previous_scan,
        )


#: The defaults every user of the navigation env shares.
DEFAULT_SPEC = NavSpec()
