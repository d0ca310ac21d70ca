"""The Recorder counts episodes, their lengths and returns from the ``valid`` mask the learn loop
hands over, so it is right under both Gymnasium autoreset modes. (It used to assume NEXT_STEP:
under SAME_STEP it skipped the first step of every episode after the first.)"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from lab.algos import LoopStep, make_agent
from lab.server.recorder import Recorder

LENGTHS = (3, 5)  # episode length of each sub-env
VECTOR_STEPS = 30
# Small settings: SAC acts at random all along, PPO updates every 10 vector steps.
HPARAMS = {
    "sac": {"hidden": (8, 8), "learning_starts": 10_000},
    "ppo": {"hidden": (8, 8), "n_steps": 10, "batch_size": 10, "n_epochs": 1},
}


class Countdown(gym.Env):
    """Episodes of ``length`` steps; step t of an episode (1, 2, ...) is rewarded t; the last
    one terminates, so an episode's return is length (length + 1) / 2."""

    observation_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, length: int) -> None:
        self.length = length

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([self.t], np.float32), float(self.t), self.t == self.length, False, {}


@pytest.mark.parametrize("algo", ["sac", "ppo"])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_episodes_and_steps_are_counted_under_either_autoreset_mode(
    tmp_path, algo: str, mode: AutoresetMode
) -> None:
    envs = SyncVectorEnv([lambda n=n: Countdown(n) for n in LENGTHS], autoreset_mode=mode)
    rec = Recorder(tmp_path, len(LENGTHS), log_every=1000, step=0, next_log=1000, nav=False)
    agent = make_agent(
        algo, envs.single_observation_space, envs.single_action_space,
        num_envs=len(LENGTHS), seed=0, **HPARAMS[algo],
    )  # fmt: skip

    def record(ls: LoopStep) -> None:
        rec.record(ls.step, ls.rewards, ls.terminated, ls.truncated, ls.valid, ls.infos)

    agent.learn(envs, VECTOR_STEPS * len(LENGTHS), callback=record)
    rec.flush()
    rows = pd.read_csv(tmp_path / "episodes.csv")
    for env, length in enumerate(LENGTHS):
        # NEXT_STEP spends one vector step on each reset; SAME_STEP resets within the last step.
        steps_per_episode = length + (mode is AutoresetMode.NEXT_STEP)
        finished = (VECTOR_STEPS + (mode is AutoresetMode.NEXT_STEP)) // steps_per_episode
        mine = rows[rows["env"] == env]
        assert mine["length"].tolist() == [length] * finished, (env, mode)
        assert mine["return"].tolist() == [length * (length + 1) / 2] * finished
        assert mine["outcome"].eq("terminated").all()
    assert rec.episodes == len(rows)
    envs.close()
