"""`lab bench train`: lab.algos training throughput against Stable-Baselines3's, same run.

For SAC and TD3 on Pendulum-v1 and on the navigation env, both libraries train with identical
settings — 256×256 networks, batch 256, one gradient update per env step, one env, the same
random warm-up — and the timed part is ``steps`` env steps *after* the warm-up, so it measures
the update loop, in alternating chunks. Both run in this process with torch at 1 thread.
Stable-Baselines3 is the ``[sb3]`` extra (``pip install 'mapless-lab[sb3]'``), imported only here.
Rows: ``{"algo", "env", "precision", "lab_sps", "sb3_sps", "ratio"}``.
"""

from __future__ import annotations

import importlib.util
import logging
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import lab.sim  # noqa: F401  (registers lab/MaplessNav-v0 for gym.make)
from lab.algos import make_agent

log = logging.getLogger(__name__)

ENVS = ("Pendulum-v1", "lab/MaplessNav-v0")
ALGOS = ("sac", "td3")
WARMUP = 256  # random-action steps before updates start (both libraries); ≥ one batch


def _make_env(env_id: str, seed: int) -> gym.Env:
    env = gym.make(env_id)
    env.reset(seed=seed)
    return env


def _lab_trainer(
    algo: str, env_id: str, seed: int, bf16: bool, hidden: tuple[int, ...] = (256, 256)
) -> Callable[[int], None]:
    """lab.algos agent after warm-up; calling it with n trains n more env steps."""
    envs = gym.vector.SyncVectorEnv([lambda: _make_env(env_id, seed)])
    agent = make_agent(
        algo, envs.single_observation_space, envs.single_action_space,
        seed=seed, hidden=hidden, batch_size=256, learning_starts=WARMUP, bf16=bf16,
    )  # fmt: skip
    agent.learn(envs, WARMUP)
    return lambda n: agent.learn(envs, agent.num_steps + n)


def _sb3_trainer(
    algo: str, env_id: str, seed: int, hidden: tuple[int, ...] = (256, 256)
) -> Callable[[int], None]:
    """The same for Stable-Baselines3 (its default MlpPolicy at ``hidden``)."""
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise

    env = _make_env(env_id, seed)
    kwargs: dict[str, Any] = {
        "policy_kwargs": {"net_arch": list(hidden)}, "batch_size": 256, "learning_starts": WARMUP,
        "train_freq": 1, "gradient_steps": 1, "seed": seed, "device": "cpu", "verbose": 0,
    }  # fmt: skip
    if algo == "td3":
        n = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), 0.1 * np.ones(n))
    model = (SAC if algo == "sac" else TD3)("MlpPolicy", env, **kwargs)
    model.learn(WARMUP)
    return lambda n: model.learn(n, reset_num_timesteps=False)


def require_sb3() -> None:
    """A ValueError saying which extra to install when Stable-Baselines3 is missing."""
    if importlib.util.find_spec("stable_baselines3") is None:
        raise ValueError(
            "lab bench train compares against Stable-Baselines3, which is not installed: "
            "pip install 'mapless-lab[sb3]'"
        )


def _timed(train: Callable[[int], None], n: int) -> float:
    start = time.perf_counter()
    train(n)
    return time.perf_counter() - start


def run_train_benchmark(
    steps: int = 1000,
    algos: tuple[str, ...] = ALGOS,
    envs: tuple[str, ...] = ENVS,
    seed: int = 0,
    rounds: int = 4,
    precisions: tuple[str, ...] = ("fp32", "bf16"),
) -> list[dict[str, Any]]:
    """Measure both libraries on every (algo, env) pair, lab once per precision.

    The ``steps`` are split into ``rounds`` alternating chunks (lab fp32, lab bf16, SB3, ...) so
    a change in machine load during the run affects all sides alike. Each row also says the
    ``precision`` of lab's updates (SB3 is always float32).
    """
    require_sb3()
    torch.set_num_threads(1)
    rows = []
    chunk = max(1, steps // rounds)
    for env_id in envs:
        for algo in algos:
            trainers = {p: _lab_trainer(algo, env_id, seed, bf16=p == "bf16") for p in precisions}
            trainers["sb3"] = _sb3_trainer(algo, env_id, seed)
            seconds = dict.fromkeys(trainers, 0.0)
            for _ in range(rounds):
                for key, train in trainers.items():
                    seconds[key] += _timed(train, chunk)
            sb3_sps = chunk * rounds / seconds["sb3"]
            for precision in precisions:
                lab_sps = chunk * rounds / seconds[precision]
                rows.append(
                    {
                        "algo": algo,
                        "env": env_id,
                        "precision": precision,
                        "lab_sps": round(lab_sps, 1),
                        "sb3_sps": round(sb3_sps, 1),
                        "ratio": round(lab_sps / sb3_sps, 2),
                    }
                )
                log.info(
                    "%s %s on %s: %.0f vs %.0f steps/s", algo, precision, env_id, lab_sps, sb3_sps
                )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """A fixed-width text table of the benchmark rows."""
    lines = [f"{'algo':<6}{'env':<20}{'prec':<6}{'lab sps':>10}{'sb3 sps':>10}{'ratio':>8}"]
    for r in rows:
        lines.append(
            f"{r['algo']:<6}{r['env']:<20}{r['precision']:<6}"
            f"{r['lab_sps']:>10.1f}{r['sb3_sps']:>10.1f}{r['ratio']:>8.2f}"
        )
    return "\n".join(lines)
