"""The baseline cells: environment × algorithm, with step budgets and hyper-parameters.

Both libraries get the same settings in each cell (256×256 networks for the off-policy
agents, as `lab bench train`). Overrides of the algorithms' paper defaults follow RL Zoo's
tuned values where it has them (Pendulum-v1: γ 0.98 and lr 1e-3 for TD3/DDPG, lr 1e-3 for SAC,
PPO's γ 0.9 / lr 1e-3 / 1024 steps × 4 envs); elsewhere the papers' defaults, with a
1000-step random warm-up so 20k-step budgets are not mostly random.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Cell:
    """One (env, algo) cell. ``hparams`` use lab.algos names; run.py maps them for SB3."""

    env: str
    algo: str
    steps: int
    eval_every: int
    num_envs: int = 1
    hparams: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.env}/{self.algo}"


_OFF = {"hidden": (256, 256), "batch_size": 256}
_PEND_TD3 = {
    **_OFF,
    "gamma": 0.98,
    "learning_rate": 1e-3,
    "learning_starts": 10_000,
    "buffer_size": 200_000,
}
_PEND_PPO = {
    "n_steps": 1024, "gamma": 0.9, "gae_lambda": 0.95, "n_epochs": 10, "learning_rate": 1e-3,
    "clip_range": 0.2, "ent_coef": 0.0,
}  # fmt: skip
_MUJOCO_OFF = {**_OFF, "learning_starts": 1000}

CELLS: list[Cell] = [  # cheapest first within each group, so short sittings finish whole cells
    Cell("Pendulum-v1", "ppo", 100_000, 5000, num_envs=4, hparams=_PEND_PPO),
    Cell(
        "Pendulum-v1",
        "sac",
        20_000,
        1000,
        hparams={**_OFF, "learning_rate": 1e-3, "learning_starts": 1000},
    ),
    Cell("Pendulum-v1", "td3", 20_000, 1000, hparams=_PEND_TD3),
    Cell("Pendulum-v1", "ddpg", 20_000, 1000, hparams=_PEND_TD3),
    Cell("InvertedPendulum-v5", "ppo", 100_000, 5000),
    Cell("InvertedPendulum-v5", "sac", 20_000, 1000, hparams=_MUJOCO_OFF),
    Cell(  # Adam 1e-3, the TD3 paper's value: at 3e-4 neither library's TD3 gets there in 20k
        "InvertedPendulum-v5", "td3", 20_000, 1000, hparams={**_MUJOCO_OFF, "learning_rate": 1e-3}
    ),
    Cell("InvertedPendulum-v5", "ddpg", 20_000, 1000, hparams=_MUJOCO_OFF),
    Cell("HalfCheetah-v5", "sac", 100_000, 5000, hparams={**_OFF, "learning_starts": 10_000}),
    Cell("HalfCheetah-v5", "td3", 100_000, 5000, hparams={**_OFF, "learning_starts": 10_000}),
    Cell("Hopper-v5", "sac", 100_000, 5000, hparams={**_OFF, "learning_starts": 10_000}),
    Cell("Hopper-v5", "td3", 100_000, 5000, hparams={**_OFF, "learning_starts": 10_000}),
]

GROUPS = {
    "pendulum": ["Pendulum-v1"],
    "inverted_pendulum": ["InvertedPendulum-v5"],
    "mujoco": ["HalfCheetah-v5", "Hopper-v5"],
}
