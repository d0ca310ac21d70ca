"""Pilot: Bug-style progress memory for the generalist — the observation ends with how far the
robot has fallen back from its best approach to the goal, and for how long it has not improved.

    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.progress train \\
        experiments/generalist/generalist.toml --seeds 3 --batched \\
        --set name=pilot3_progress --set train.total_steps=300000
    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.progress heldout \\
        pilot3_progress-s0 pilot3_progress-s1 pilot3_progress-s2

The held-out failures of `rooms` and `escape` are a memoryless policy's: it drives at the wall
between it and the goal, slides into a corner and turns there until the time limit, or leaves
on a detour and turns back to the goal halfway. The Bug algorithms get out of such places
with one remembered number, the distance to the goal where the robot met the wall. This pilot
gives the policy two such numbers, both computed from the goal distance it already observes
(no map, nothing of the arena): the detour, (d − d_best) / `DETOUR_M` clipped to [0, 1], where
d_best is the least distance so far this episode; and the stall, the control steps since d_best
last fell by `IMPROVE_M`, over `STALL_STEPS`, clipped to [0, 1]. A detour reads > 0 once the
robot has turned away from a closer point; a corner it spins in reads a growing stall.

This is a pilot, so the lab's config cannot name it: it patches NavVecEnv in-process
(`experiments.generalist.pilots.extra_obs`). Checkpoints trained this way only load under it.
"""

from __future__ import annotations

import numpy as np

from experiments.generalist.pilots import extra_obs
from lab.sim.kernels import S_GX, S_GY, S_X, S_Y
from lab.sim.vec_env import NavVecEnv

DETOUR_M = 2.0  # m of fall-back from the best approach that read as 1
IMPROVE_M = 0.05  # m the best approach must shrink by to count as progress
STALL_STEPS = 200  # control steps without progress that read as 1 (20 s at dt = 0.1 s)


def _distance(env: NavVecEnv, rows: np.ndarray | slice) -> np.ndarray:
    s = env.sim.state[rows]
    return np.hypot(s[:, S_GX] - s[:, S_X], s[:, S_GY] - s[:, S_Y])


def init(env: NavVecEnv) -> None:
    env._best = np.zeros(env.num_envs)
    env._stall = np.zeros(env.num_envs)


def restart(env: NavVecEnv, rows: np.ndarray) -> None:
    env._best[rows] = _distance(env, rows)
    env._stall[rows] = 0.0


def advance(env: NavVecEnv, rows: np.ndarray) -> None:
    d = _distance(env, rows)
    improved = d < env._best[rows] - IMPROVE_M
    env._best[rows] = np.where(improved, d, env._best[rows])
    env._stall[rows] = np.where(improved, 0.0, env._stall[rows] + 1.0)


def features(env: NavVecEnv) -> np.ndarray:
    detour = (_distance(env, slice(None)) - env._best) / DETOUR_M
    stall = env._stall / STALL_STEPS
    return np.clip(np.stack([detour, stall], axis=1), 0.0, 1.0).astype(np.float32)


def install() -> None:
    """Patch NavVecEnv so every observation ends with the detour and stall features."""
    extra_obs.install(2, init, restart, advance, features)


if __name__ == "__main__":
    extra_obs.main(install)
