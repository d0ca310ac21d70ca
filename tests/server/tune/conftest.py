"""Tiny experiments for tuning tests: the empty world, 50-step episodes, a few hundred env steps."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

ALGOS: dict[str, str] = {
    "ppo": """
[algo]
name = "ppo"
hidden = [16, 16]
n_steps = 50
batch_size = 50
n_epochs = 2
""",
    "sac": """
[algo]
name = "sac"
hidden = [16, 16]
learning_starts = 50
batch_size = 32
""",
}


def experiment_text(search: str, algo: str = "ppo", total_steps: int = 200) -> str:
    """An experiment file with two evaluations (half-way and at the end), 2 episodes each."""
    return f"""
name = "tiny"
[world]
preset = "empty"
[env]
max_episode_steps = 50
{ALGOS[algo]}
[train]
total_steps = {total_steps}
num_envs = 2
eval_every = {total_steps // 2}
eval_episodes = 2
checkpoint_every = {total_steps // 2}
log_every = 100

[search]
{search}
"""


@pytest.fixture
def write_experiment(tmp_path: Path) -> Callable[..., Path]:
    """``write_experiment(search, algo="ppo"|"sac", name="exp.toml", total_steps=200) -> path``."""

    def write(
        search: str, algo: str = "ppo", name: str = "exp.toml", total_steps: int = 200
    ) -> Path:
        path = tmp_path / name
        path.write_text(experiment_text(search, algo, total_steps), encoding="utf-8")
        return path

    return write
