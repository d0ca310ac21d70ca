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

This is a pilot, so the lab's config cannot name it: ``install()`` patches ``NavVecEnv`` (which
both training and evaluation step) in-process, and the two sub-commands run ``lab train`` and
``pilots.heldout`` under the patch. Checkpoints trained this way only load under it.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from lab.sim.kernels import S_X, S_Y, S_YAW
from lab.sim.vec_env import NavVecEnv

# control steps (2 s and 10 s at dt = 0.1 s); the environment variable TRAIL_STEPS="a,b,..."
# sets others for a run and must be set the same for its evaluation
TRAIL_STEPS = tuple(float(t) for t in os.environ.get("TRAIL_STEPS", "20,100").split(","))


def install() -> None:
    """Patch NavVecEnv so every observation ends with the trail features."""
    init, reset, step = NavVecEnv.__init__, NavVecEnv.reset, NavVecEnv.step
    extra = 2 * len(TRAIL_STEPS)

    def patched_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:  # its final_obs would lack the trail
            raise ValueError("autoreset_mode: the trail pilot steps NEXT_STEP or DISABLED")
        base = self.single_observation_space
        low = np.concatenate([base.low, -np.ones(extra, np.float32)])
        high = np.concatenate([base.high, np.ones(extra, np.float32)])
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._trail = np.zeros((self.num_envs, len(TRAIL_STEPS), 2))
        self._trail_scale = np.array(
            [self.sim.robot.v_max * self.nav_spec.dt * tau for tau in TRAIL_STEPS]
        )

    def restart(self, rows: np.ndarray) -> None:
        self._trail[rows] = self.sim.state[rows][:, None, [S_X, S_Y]]

    def advance(self, rows: np.ndarray) -> None:
        here = self.sim.state[rows][:, None, [S_X, S_Y]]
        self._trail[rows] += (here - self._trail[rows]) / np.array(TRAIL_STEPS)[None, :, None]

    def features(self) -> np.ndarray:
        state = self.sim.state
        behind = self._trail - state[:, None, [S_X, S_Y]]
        cos, sin = np.cos(state[:, S_YAW])[:, None], np.sin(state[:, S_YAW])[:, None]
        ahead = cos * behind[..., 0] + sin * behind[..., 1]
        left = -sin * behind[..., 0] + cos * behind[..., 1]
        scaled = np.stack([ahead, left], axis=-1) / self._trail_scale[None, :, None]
        return np.clip(scaled, -1.0, 1.0).reshape(self.num_envs, -1).astype(np.float32)

    def patched_reset(self, *, seed=None, options=None):
        mask = np.asarray((options or {}).get("reset_mask", self._all), dtype=np.bool_)
        obs, info = reset(self, seed=seed, options=options)
        restart(self, np.flatnonzero(mask))
        return np.concatenate([obs, features(self)], axis=1), info

    def patched_step(self, actions, active=None):
        if active is not None:
            stepped = np.asarray(active, dtype=np.bool_)
            restarted = np.zeros(self.num_envs, dtype=np.bool_)
        elif self.autoreset_mode == AutoresetMode.NEXT_STEP:
            restarted = self._needs_reset.copy()
            stepped = ~restarted
        else:
            stepped, restarted = self._all, np.zeros(self.num_envs, dtype=np.bool_)
        obs, rewards, terminated, truncated, infos = step(self, actions, active)
        advance(self, np.flatnonzero(stepped))
        restart(self, np.flatnonzero(restarted))
        return np.concatenate([obs, features(self)], axis=1), rewards, terminated, truncated, infos

    NavVecEnv.__init__ = patched_init
    NavVecEnv.reset = patched_reset
    NavVecEnv.step = patched_step


def main() -> None:
    command, rest = sys.argv[1], sys.argv[2:]
    install()
    if command == "train":
        from lab.cli import main as lab_main

        lab_main(["train", *rest])
    elif command == "heldout":
        from experiments.generalist.pilots import heldout

        sys.argv = ["heldout", *rest]
        heldout.main()
    else:
        raise SystemExit(f"command: must be train or heldout, got {command!r}")


if __name__ == "__main__":
    main()
