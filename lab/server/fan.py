"""Trajectory fans: N episodes from (about) one start, to see how robust a policy's route is.

Two ways to make N episodes differ from one start and goal:

- **start jitter**: the deterministic policy from N starts drawn around the start (Gaussian,
  ``jitter_m`` in x and y, ``jitter_rad`` in heading; draws where the robot does not fit are
  redrawn), so a route that holds only from the exact start shows as a fan that frays;
- **stochastic**: N episodes from the exact start with a policy that samples its trained action
  distribution (`sampling_policy`), each with its own noise.

Both run in one batch (lab.server.stress's `rollouts`), seeded: the same seed gives the same fan.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lab.algos import load_policy_state
from lab.server.checkpoint import load_checkpoint
from lab.server.planners import is_planner_file, read_planner
from lab.server.stress import OUTCOME_CODES, Acts, Cancel, Rollouts, free_cells, rollouts
from lab.sim import World

MAX_ROLLOUTS = 256
_DRAWS = 8  # candidate starts drawn per rollout before giving up on a cramped start


@dataclass(frozen=True)
class Fan:
    """N episodes from ``starts`` (pose dicts) to ``goal``: their `Rollouts` with paths."""

    starts: list[dict[str, float]]
    goal: dict[str, float]
    runs: Rollouts

    def count(self, outcome: str) -> int:
        """Episodes that ended in ``outcome`` ("goal", "collision", "timeout")."""
        return int(np.count_nonzero(self.runs.outcome == OUTCOME_CODES[outcome]))


def sampling_policy(path: str | Path, seed: int = 0) -> Acts:
    """The checkpoint's policy sampling its trained distribution in batches (SAC/PPO their
    Gaussian, DDPG/TD3 their exploration noise), from its own generator seeded ``seed``: light
    (no agent is rebuilt) and reproducible, as a fan needs. A planner file's planner has no
    distribution: it is returned as it is (its fan differs only by the starts' jitter)."""
    if is_planner_file(path):
        return read_planner(path).policy()
    policy = load_policy_state(load_checkpoint(path)["policy"], deterministic=False)
    policy.seed(seed)
    return policy


def jittered_starts(
    world: World,
    start: Mapping[str, float],
    goal: Mapping[str, float],
    n: int,
    jitter_m: float,
    jitter_rad: float,
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
) -> list[dict[str, float]]:
    """``n`` starts drawn around ``start`` where the robot fits (the first is ``start`` itself).
    Fewer come back when the start is so cramped that most draws touch something."""
    rng = np.random.default_rng(seed)
    k = n * _DRAWS
    xy = np.array([start["x"], start["y"]]) + rng.normal(0.0, jitter_m, (k, 2))
    yaw = float(start.get("yaw", 0.0)) + rng.normal(0.0, jitter_rad, k)
    xy[0], yaw[0] = (start["x"], start["y"]), float(start.get("yaw", 0.0))
    hw, hh = world.arena.width / 2, world.arena.height / 2
    inside = (np.abs(xy[:, 0]) < hw) & (np.abs(xy[:, 1]) < hh)
    ok = np.zeros(k, dtype=np.bool_)
    ok[inside] = free_cells(world, xy[inside], goal, env_kwargs, as_start=True)
    chosen = np.flatnonzero(ok)[:n]
    return [{"x": float(xy[i, 0]), "y": float(xy[i, 1]), "yaw": float(yaw[i])} for i in chosen]


def trajectory_fan(
    policy: Acts,
    world: World,
    start: Mapping[str, float],
    goal: Mapping[str, float],
    n: int = 16,
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    jitter_m: float = 0.1,
    jitter_rad: float = 0.25,
    seed: int = 0,
    cancel: Cancel | None = None,
) -> Fan | None:
    """``n`` episodes of ``policy`` to ``goal`` from starts jittered around ``start`` (jitter
    0: all from ``start``, for a sampling policy). None when cancelled."""
    if not isinstance(n, int) or not 1 <= n <= MAX_ROLLOUTS:
        raise ValueError(f"rollouts: must be a whole number in 1..{MAX_ROLLOUTS}, got {n!r}")
    for name, value in (("jitter_m", jitter_m), ("jitter_rad", jitter_rad)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name}: must be in 0..1, got {value:g}")
    goal = {k: float(v) for k, v in goal.items()}
    if jitter_m == 0.0 and jitter_rad == 0.0:
        here = np.array([[start["x"], start["y"]]])
        if not free_cells(world, here, goal, env_kwargs, as_start=True)[0]:
            raise ValueError(
                f"start: the robot does not fit at ({start['x']:.2f}, {start['y']:.2f})"
            )
        starts = [{k: float(v) for k, v in start.items()}] * n
    else:
        starts = jittered_starts(world, start, goal, n, jitter_m, jitter_rad, env_kwargs, seed)
        if not starts:
            raise ValueError("start: no jittered start where the robot fits (less jitter?)")
    runs = rollouts(
        policy, world, starts, [goal], env_kwargs, seed=seed, record_paths=True, cancel=cancel
    )
    return None if runs is None else Fan(starts, goal, runs)
