"""Helpers for the UI and browser tests: scripted policies, a tiny run's config, a server."""

from __future__ import annotations

import random

import numpy as np
import viser


class Seeker:
    """Turns towards the goal bearing (from NavEnv's documented observation) and drives."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        bearing = float(np.arctan2(obs[-4], obs[-3]))
        forward = 1.0 if abs(bearing) < 0.5 else -1.0
        return np.array([forward, np.clip(2.0 * bearing, -1.0, 1.0)], dtype=np.float32)


class Straight:
    """Full speed ahead, never turning: ends in a wall or an obstacle."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.array([1.0, 0.0], dtype=np.float32)


TINY = {
    "world": {"preset": "cluttered"},
    "algo": {"name": "td3", "learning_starts": 100, "batch_size": 32, "hidden": [32, 32]},
    "train": {
        "total_steps": 600,
        "num_envs": 2,
        "checkpoint_every": 200,
        "eval_every": 300,
        "eval_episodes": 2,
        "log_every": 100,
    },
    "env": {"max_episode_steps": 50},
}


def make_server() -> viser.ViserServer:
    """A viser server on a free port (it moves up from the one asked for when taken)."""
    return viser.ViserServer(host="127.0.0.1", port=random.randint(20000, 40000), verbose=False)
