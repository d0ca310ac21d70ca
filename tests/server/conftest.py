"""Shared fixtures for the engine tests: a tiny experiment that trains in a few seconds."""

from __future__ import annotations

import copy

import pytest

TINY = {
    "name": "tiny",
    "world": {"preset": "cluttered"},
    "env": {"max_episode_steps": 60},
    "algo": {"name": "sac", "hidden": [16, 16], "learning_starts": 100, "batch_size": 32},
    "train": {
        "total_steps": 800,
        "num_envs": 4,
        "checkpoint_every": 200,
        "eval_every": 400,
        "eval_episodes": 2,
        "log_every": 100,
    },
}


@pytest.fixture
def tiny_dict() -> dict:
    """A fresh copy of the tiny experiment as a plain dict."""
    return copy.deepcopy(TINY)


@pytest.fixture
def tiny_config(tiny_dict):
    from lab.server import ExperimentConfig

    return ExperimentConfig.from_dict(tiny_dict)
