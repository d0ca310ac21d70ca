"""Pilot: odometry memory for the generalist — the observation ends with "trail" vectors.

    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.trail train \\
        experiments/generalist/generalist.toml --seeds 3 --batched \\
        --set name=pilot3_trail --set train.total_steps=300000
    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.trail heldout pilot3_trail-s0 ...

A policy without memory circles in the local minima of `escape` and `rooms` (a quarter of those
episodes spin, from 150k training steps to 1.5M). The cheapest memory a mapless robot has is its
odometry: for each time constant τ in ``TRAIL_STEPS`` the env keeps an exponential average of
the robot's past positions, m ← m + (p − m)/τ (m = p at reset), and the observation gains
m − p in the robot frame (x ahead, y left), divided by v_max·dt·τ (the lag of a robot driving
straight at full speed, so that reads about (−1, 0)) and clipped to [−1, 1]. Circling or
rocking in place reads near (0, 0) on the long trail; driving on reads far behind. The
features depend only on the robot's own motion, not on the arena.

This is a pilot, so the lab's config cannot name it: it patches NavVecEnv in-process
(`experiments.generalist.pilots.extra_obs`). Checkpoints trained this way only load under it.
"""

from __future__ import annotations

import os

import numpy as np

from experiments.generalist.pilots import extra_obs
from lab.sim.kernels import S_X, S_Y, S_YAW
from lab.sim.vec_env import NavVecEnv

# control steps (2 s and 10 s at dt = 0.1 s); the environment variable TRAIL_STEPS="a,b,..."
# sets others for a run and must be set the same for its evaluation
TRAIL_STEPS = tuple(float(t) for t in os.environ.get("TRAIL_STEPS", "20,100").split(","))


def init(env: NavVecEnv) -> None:
    env._trail = np.zeros((env.num_envs, len(TRAIL_STEPS), 2))
    env._trail_scale = np.array([env.sim.robot.v_max * env.nav_spec.dt * t for t in TRAIL_STEPS])


def restart(env: NavVecEnv, rows: np.ndarray) -> None:
    env._trail[rows] = env.sim.state[rows][:, None, [S_X, S_Y]]


def advance(env: NavVecEnv, rows: np.ndarray) -> None:
    here = env.sim.state[rows][:, None, [S_X, S_Y]]
    env._trail[rows] += (here - env._trail[rows]) / np.array(TRAIL_STEPS)[None, :, None]


def features(env: NavVecEnv) -> np.ndarray:
    state = env.sim.state
    behind = env._trail - state[:, None, [S_X, S_Y]]
    cos, sin = np.cos(state[:, S_YAW])[:, None], np.sin(state[:, S_YAW])[:, None]
    ahead = cos * behind[..., 0] + sin * behind[..., 1]
    left = -sin * behind[..., 0] + cos * behind[..., 1]
    scaled = np.stack([ahead, left], axis=-1) / env._trail_scale[None, :, None]
    return np.clip(scaled, -1.0, 1.0).reshape(env.num_envs, -1).astype(np.float32)


def install() -> None:
    """Patch NavVecEnv so every observation ends with the trail features."""
    extra_obs.install(2 * len(TRAIL_STEPS), init, restart, advance, features)


if __name__ == "__main__":
    extra_obs.main(install)
