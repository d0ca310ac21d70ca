"""BatchSim's scalar settings: their checks (a one-line ValueError naming the setting and its
range) and the parameter vector the step kernels read them from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lab.sim.lidar import LidarSpec
from lab.sim.robot import RobotSpec

MAX_SPEED_ERROR = 0.5  # a fraction of the commanded speed


def check_speed_error(value: Any) -> float:
    """``speed_error`` as a float, or a one-line ValueError naming it and its range."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not 0.0 <= value <= MAX_SPEED_ERROR
    ):
        raise ValueError(
            f"speed_error: must be a fraction in [0, {MAX_SPEED_ERROR:g}], got {value!r}"
        )
    return float(value)


def check_flags(**flags: Any) -> None:
    """Each named flag must be a bool."""
    for name, flag in flags.items():
        if not isinstance(flag, bool):
            raise ValueError(f"{name}: must be True or False, got {flag!r}")


def check_episode_settings(dt: float, goal_radius: float, max_episode_steps: int | None) -> None:
    """The step length, the goal radius and the time limit (None: no limit)."""
    if not dt > 0:
        raise ValueError(f"dt: must be > 0, got {dt}")
    if not goal_radius > 0:
        raise ValueError(f"goal_radius: must be > 0, got {goal_radius}")
    if max_episode_steps is not None and (
        not isinstance(max_episode_steps, int) or max_episode_steps < 1
    ):
        raise ValueError(
            f"max_episode_steps: must be a positive integer or None, got {max_episode_steps!r}"
        )


def kernel_params(
    robot: RobotSpec,
    lidar: LidarSpec,
    dt: float,
    goal_radius: float,
    max_episode_steps: int | None,
    goal_scale: float,
) -> np.ndarray:
    """The float64 vector `batch_kernels` index with the P_* constants of `kernels`.

    ``goal_scale`` is the fixed goal range of observation version 2, or 0 for version 1 (the
    goal distance over the arena's diagonal)."""
    n = lidar.beams
    return np.array(
        [
            robot.v_min,
            robot.v_max,
            robot.w_max,
            robot.radius,
            dt,
            lidar.range_min,
            lidar.range_max,
            goal_radius,
            lidar.first_angle,
            lidar.spacing if n > 1 else 2.0 * math.pi,
            float(lidar.full_circle or n == 1),
            float(max_episode_steps or 0),
            goal_scale,
        ],
        dtype=np.float64,
    )
