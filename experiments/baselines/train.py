"""Train one (cell, library, seed) and write its evaluation curve as CSV.

Every ``cell.eval_every`` env steps the current policy runs 10 deterministic episodes on a
separate env (seeds 10 000 + i, the same for both libraries); each row of the CSV is
``step, mean_return, std_return, wall_s``. The file is written as ``*.part`` and renamed when
the run finishes, so a finished run is exactly a ``.csv`` that exists.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from experiments.baselines.cells import Cell

EVAL_EPISODES = 10
EVAL_SEED = 10_000


def evaluate(act: Callable[[np.ndarray], np.ndarray], env_id: str) -> tuple[float, float]:
    """Mean and std of the undiscounted return over ``EVAL_EPISODES`` fixed-seed episodes."""
    env = gym.make(env_id)
    returns = []
    for i in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs[None])[0])
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns)), float(np.std(returns))


class CurveWriter:
    """Appends evaluation rows to ``path.part``; ``finish`` renames it to ``path``."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.part = path, path.with_suffix(".csv.part")
        self.file = self.part.open("w", newline="")
        self.writer = csv.writer(self.file)
        self.writer.writerow(["step", "mean_return", "std_return", "wall_s"])
        self.start = time.perf_counter()

    def row(self, step: int, mean: float, std: float) -> None:
        self.writer.writerow(
            [step, f"{mean:.3f}", f"{std:.3f}", f"{time.perf_counter() - self.start:.1f}"]
        )
        self.file.flush()

    def finish(self) -> None:
        self.file.close()
        self.part.rename(self.path)


def train_lab(
    cell: Cell, seed: int, out: Path, autoreset: AutoresetMode = AutoresetMode.NEXT_STEP
) -> None:
    """``autoreset``: Gymnasium's default NEXT_STEP spends one env step (counted in the
    budget, not stored) on each reset; SAME_STEP resets within the step that ends an episode,
    as SB3's VecEnv does, so that every counted step is a stored transition."""
    from lab.algos import make_agent

    envs = gym.make_vec(
        cell.env,
        num_envs=cell.num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": autoreset},
    )
    agent = make_agent(
        cell.algo, envs.single_observation_space, envs.single_action_space,
        num_envs=cell.num_envs, seed=seed, **cell.hparams,
    )  # fmt: skip
    writer = CurveWriter(out)
    next_eval = cell.eval_every

    def callback(step: Any) -> None:
        nonlocal next_eval
        if step.step >= next_eval:
            writer.row(step.step, *evaluate(agent.policy().act, cell.env))
            next_eval += cell.eval_every

    agent.learn(envs, cell.steps, callback)
    writer.finish()


# lab.algos config names → SB3 constructor names, for the settings both libraries share. Every
# one is passed explicitly from lab's resolved config (its defaults overridden by the cell), so
# SB3's own defaults never leak in: its TD3 and DDPG default to Adam 1e-3 where lab (following
# the TD3 authors' current code) uses 3e-4, which made the InvertedPendulum TD3 cell unequal.
_SHARED_OFF_POLICY = {
    "learning_rate": "learning_rate", "buffer_size": "buffer_size", "batch_size": "batch_size",
    "gamma": "gamma", "tau": "tau", "learning_starts": "learning_starts",
}  # fmt: skip
_SHARED_BY_ALGO = {
    "ppo": {
        "learning_rate": "learning_rate", "n_steps": "n_steps", "batch_size": "batch_size",
        "n_epochs": "n_epochs", "gamma": "gamma", "gae_lambda": "gae_lambda",
        "clip_range": "clip_range", "clip_range_vf": "clip_range_vf", "ent_coef": "ent_coef",
        "vf_coef": "vf_coef", "max_grad_norm": "max_grad_norm",
        "normalize_advantage": "normalize_advantage", "target_kl": "target_kl",
    },
    "sac": {**_SHARED_OFF_POLICY, "target_entropy": "target_entropy"},
    "td3": {
        **_SHARED_OFF_POLICY, "policy_noise": "target_policy_noise",
        "noise_clip": "target_noise_clip", "policy_delay": "policy_delay",
    },
    "ddpg": _SHARED_OFF_POLICY,
}  # fmt: skip


def lab_config(cell: Cell) -> dict[str, Any]:
    """lab.algos' resolved hyper-parameters for ``cell``: the algorithm's defaults, then the
    cell's overrides."""
    from lab.algos import ALGORITHMS

    return {**ALGORITHMS[cell.algo].defaults, **cell.hparams}


def sb3_kwargs(algo: str, cfg: dict[str, Any]) -> dict[str, Any]:
    """SB3 constructor arguments carrying lab's resolved settings ``cfg`` (`lab_config`)."""
    kwargs = {sb3: cfg[lab] for lab, sb3 in _SHARED_BY_ALGO[algo].items()}
    if algo == "sac":
        if kwargs["target_entropy"] is None:
            kwargs["target_entropy"] = "auto"  # −|A|, as lab's None
        kwargs["ent_coef"] = f"auto_{cfg['init_alpha']}"
    if algo == "ppo":
        kwargs["policy_kwargs"] = {
            "net_arch": {"pi": list(cfg["hidden"]), "vf": list(cfg["hidden"])},
            "optimizer_kwargs": {"eps": cfg["adam_eps"]},
        }
    else:
        kwargs["policy_kwargs"] = {"net_arch": list(cfg["hidden"])}
        kwargs.update(train_freq=1, gradient_steps=cfg["gradient_steps"])
    return kwargs


def _sb3_model(cell: Cell, seed: int) -> tuple[Any, Any]:
    """The SB3 model for ``cell`` with lab's resolved hyper-parameters, and its VecNormalize."""
    from stable_baselines3 import DDPG, PPO, SAC, TD3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = lab_config(cell)
    kwargs = sb3_kwargs(cell.algo, cfg)
    common = {"seed": seed, "device": "cpu", "verbose": 0}
    venv = make_vec_env(cell.env, n_envs=cell.num_envs, seed=seed)
    if cell.algo == "ppo":
        venv = VecNormalize(
            venv, norm_obs=cfg["normalize_obs"], norm_reward=cfg["normalize_reward"],
            gamma=cfg["gamma"],
        )  # fmt: skip
        return PPO("MlpPolicy", venv, **kwargs, **common), venv
    if cell.algo in ("td3", "ddpg"):
        n_act = venv.action_space.shape[0]
        sigma = cfg["exploration_noise"]  # normalised action units in both
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_act), sigma * np.ones(n_act))
    cls = {"sac": SAC, "td3": TD3, "ddpg": DDPG}[cell.algo]
    return cls("MlpPolicy", venv, **kwargs, **common), None


def train_sb3(cell: Cell, seed: int, out: Path) -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    model, vecnorm = _sb3_model(cell, seed)
    writer = CurveWriter(out)

    def act(obs: np.ndarray) -> np.ndarray:
        if vecnorm is not None:
            obs = vecnorm.normalize_obs(obs)
        return model.predict(obs, deterministic=True)[0]

    class Evaluate(BaseCallback):
        next_eval = cell.eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                writer.row(self.num_timesteps, *evaluate(act, cell.env))
                self.next_eval += cell.eval_every
            return True

    model.learn(cell.steps, callback=Evaluate())
    writer.finish()


def train(
    cell: Cell, lib: str, seed: int, out: Path, autoreset: AutoresetMode = AutoresetMode.NEXT_STEP
) -> Path:
    """Run one training job in this process (torch at 1 thread); ``autoreset`` is lab's
    vector env mode (`train_lab`; SB3 always resets within the step)."""
    torch.set_num_threads(1)
    if lib == "lab":
        train_lab(cell, seed, out, autoreset)
    else:
        train_sb3(cell, seed, out)
    return out
