"""Pilot plumbing: extra observation features patched onto NavVecEnv, and the sub-commands
that train and evaluate under the patch.

A pilot's features are not a lab option, so no config can name them: `install` patches
``NavVecEnv`` (which both training and evaluation step) in-process, and `main` runs
``lab train`` or ``pilots.heldout`` under the patch. Checkpoints trained this way only load
under the same patch.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from lab.sim.vec_env import NavVecEnv

#: (env, rows) → None: (re)start or advance the feature state of those envs
Update = Callable[[NavVecEnv, np.ndarray], None]


def install(
    width: int,
    init: Callable[[NavVecEnv], None],
    restart: Update,
    advance: Update,
    features: Callable[[NavVecEnv], np.ndarray],
) -> None:
    """Patch NavVecEnv so every observation ends with ``features(env)`` (num_envs × width,
    in [−1, 1]): ``init`` makes the state after the env's own, ``restart`` runs on the envs
    that reset, ``advance`` on those that stepped."""
    base_init, base_reset, base_step = NavVecEnv.__init__, NavVecEnv.reset, NavVecEnv.step

    def patched_init(self, *args, **kwargs):
        base_init(self, *args, **kwargs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:  # its final_obs would lack them
            raise ValueError("autoreset_mode: a feature pilot steps NEXT_STEP or DISABLED")
        base = self.single_observation_space
        low = np.concatenate([base.low, -np.ones(width, np.float32)])
        high = np.concatenate([base.high, np.ones(width, np.float32)])
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        init(self)

    def patched_reset(self, *, seed=None, options=None):
        mask = np.asarray((options or {}).get("reset_mask", self._all), dtype=np.bool_)
        obs, info = base_reset(self, seed=seed, options=options)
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
        obs, rewards, terminated, truncated, infos = base_step(self, actions, active)
        advance(self, np.flatnonzero(stepped))
        restart(self, np.flatnonzero(restarted))
        return np.concatenate([obs, features(self)], axis=1), rewards, terminated, truncated, infos

    NavVecEnv.__init__ = patched_init
    NavVecEnv.reset = patched_reset
    NavVecEnv.step = patched_step


def main(install_pilot: Callable[[], None]) -> None:
    """``train ARGS`` (as ``lab train ARGS``) or ``heldout ARGS`` (as ``pilots.heldout``) under
    the pilot's patch."""
    if len(sys.argv) < 2:
        raise SystemExit("usage: python -m experiments.generalist.pilots.PILOT train|heldout ...")
    command, rest = sys.argv[1], sys.argv[2:]
    install_pilot()
    if command == "train":
        from lab.cli import main as lab_main

        lab_main(["train", *rest])
    elif command == "heldout":
        from experiments.generalist.pilots import heldout

        sys.argv = ["heldout", *rest]
        heldout.main()
    else:
        raise SystemExit(f"command: must be train or heldout, got {command!r}")
