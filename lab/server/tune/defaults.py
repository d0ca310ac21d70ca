"""Default search spaces, used when an experiment file has no `[search]` table.

The ranges follow the practice of RL Zoo's tuning scripts — learning rates and soft-update
rates on a log scale, discount factors, batch sizes and network widths as a few sensible
choices, PPO's clip range, epochs and GAE λ around their paper values — narrowed to what is
plausible for a small navigation policy. Every algorithm's space also searches the reward
shaping (goal bonus, collision penalty, progress factor c, time penalty): the thesis found
the reward the hardest thing to get right, so the default is to let the search answer it.
A Gymnasium env (`env.id`) has no reward weights to search: its default space is the
algorithm's alone.
"""

from __future__ import annotations

from typing import Any

from lab.server import ExperimentConfig
from lab.server.tune.search_space import SearchSpace

_NETS = [[64, 64], [256, 256], [400, 300]]

_OFF_POLICY: dict[str, dict[str, Any]] = {
    "algo.learning_rate": {"type": "float", "low": 1e-5, "high": 3e-3, "log": True},
    "algo.gamma": {"type": "categorical", "choices": [0.95, 0.98, 0.99, 0.995]},
    "algo.tau": {"type": "float", "low": 1e-3, "high": 0.05, "log": True},
    "algo.batch_size": {"type": "categorical", "choices": [64, 128, 256, 512]},
    "algo.hidden": {"type": "categorical", "choices": _NETS},
    "algo.learning_starts": {"type": "categorical", "choices": [1_000, 5_000, 10_000]},
}

_ALGO_SPACES: dict[str, dict[str, dict[str, Any]]] = {
    "ddpg": {
        **_OFF_POLICY,
        "algo.exploration_noise": {"type": "float", "low": 0.05, "high": 0.5},
    },
    "td3": {
        **_OFF_POLICY,
        "algo.exploration_noise": {"type": "float", "low": 0.05, "high": 0.5},
        "algo.policy_noise": {"type": "float", "low": 0.1, "high": 0.4},
        "algo.policy_delay": {"type": "int", "low": 1, "high": 4},
    },
    "sac": {
        **_OFF_POLICY,
        "algo.init_alpha": {"type": "float", "low": 0.01, "high": 1.0, "log": True},
    },
    "ppo": {
        "algo.learning_rate": {"type": "float", "low": 1e-5, "high": 3e-3, "log": True},
        "algo.gamma": {"type": "categorical", "choices": [0.95, 0.98, 0.99, 0.995]},
        "algo.n_steps": {"type": "categorical", "choices": [256, 512, 1024, 2048]},
        "algo.batch_size": {"type": "categorical", "choices": [32, 64, 128, 256]},
        "algo.n_epochs": {"type": "int", "low": 3, "high": 20},
        "algo.gae_lambda": {"type": "categorical", "choices": [0.9, 0.95, 0.98, 0.99]},
        "algo.clip_range": {"type": "float", "low": 0.1, "high": 0.4},
        "algo.ent_coef": {"type": "float", "low": 1e-8, "high": 0.05, "log": True},
        "algo.hidden": {"type": "categorical", "choices": _NETS[:2]},
    },
}

REWARD_SPACE: dict[str, dict[str, Any]] = {
    "reward.weights.goal": {"type": "float", "low": 10.0, "high": 200.0},
    "reward.weights.collision": {"type": "float", "low": -200.0, "high": -10.0},
    "reward.weights.progress": {"type": "float", "low": 1.0, "high": 60.0, "log": True},
    "reward.weights.time": {"type": "float", "low": -0.5, "high": 0.0},
}


def default_search_table(algo: str, reward: bool = True) -> dict[str, dict[str, Any]]:
    """The default `[search]` table for ``algo``: its hyper-parameters, then the reward
    weights unless ``reward`` is False (a Gymnasium env has its own, fixed reward)."""
    if algo not in _ALGO_SPACES:
        known = ", ".join(sorted(_ALGO_SPACES))
        raise ValueError(
            f"no default search space for algo {algo!r} (defaults exist for {known}); "
            "declare a [search] table"
        )
    return {**_ALGO_SPACES[algo], **(REWARD_SPACE if reward else {})}


def default_search_space(config: ExperimentConfig) -> SearchSpace:
    """The default space for the config's algorithm (and env: reward weights for navigation),
    without the choices its budget cannot train (lab.server.trainable): a warm-up or an
    off-policy batch of ``train.total_steps`` or more; a key left with no choice is not searched
    (the config's own value stays)."""
    table = default_search_table(config.algo.name, reward=not config.is_gym)
    total = config.train.total_steps
    fits = {"algo.learning_starts": lambda v: v < total, "algo.batch_size": lambda v: v <= total}
    if config.algo.name == "ppo":
        fits = {"algo.n_steps": lambda v: v * config.train.num_envs <= total}
    for key, ok in fits.items():
        if key in table:
            choices = [c for c in table[key]["choices"] if ok(c)]
            if choices:
                table[key] = {**table[key], "choices": choices}
            else:
                del table[key]
    return SearchSpace.from_table(table)
