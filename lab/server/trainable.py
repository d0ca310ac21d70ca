"""Settings that cannot train, refused before a run folder exists.

Each hyper-parameter can be valid alone and the combination still never learn: a run whose
warm-up (``learning_starts``) outlasts its budget, or whose batch is larger than what it will
ever hold, "finishes" without one gradient update; a replay buffer or a network larger than the
machine's memory dies in a traceback after its folder was made. `check_schedule` (part of every
config's validation) and `check_memory` (in `create_run`: it depends on the machine) refuse them
with one line naming the key and the bound.
"""

from __future__ import annotations

import itertools
import os
from typing import Any

from lab.algos import ALGORITHMS
from lab.server.config_sections import ConfigError
from lab.sim import observation_size

#: float32 copies per network parameter: weights, gradients, Adam's two moments, a target copy.
_COPIES_PER_PARAM = 5
_FLOAT = 4  # bytes


def _hparams(cfg: Any) -> dict[str, Any]:
    return {**ALGORITHMS[cfg.algo.name].defaults, **cfg.algo.hparams}


def check_schedule(cfg: Any) -> None:
    """Refuse a schedule under which no update ever runs, or a stop_at_success with no
    evaluation to stop on (ConfigError naming the key)."""
    if cfg.train.stop_at_success is not None and cfg.train.eval_episodes == 0:
        raise ConfigError(
            "train.stop_at_success: needs evaluations to stop on (train.eval_episodes >= 1, got 0)"
        )
    hp, total = _hparams(cfg), cfg.train.total_steps
    if "n_steps" in hp:  # on-policy: an update after each rollout of n_steps x num_envs
        rollout = hp["n_steps"] * cfg.train.num_envs
        if rollout > total:
            raise ConfigError(
                f"algo.n_steps: a rollout of n_steps x train.num_envs = {rollout} steps must "
                f"fit in train.total_steps = {total}, or no update ever runs"
            )
        if hp["batch_size"] > rollout:
            raise ConfigError(
                f"algo.batch_size: must be <= a rollout's n_steps x train.num_envs = {rollout} "
                f"(what each update has), got {hp['batch_size']}"
            )
        return
    if hp["learning_starts"] >= total:
        raise ConfigError(
            f"algo.learning_starts: must be < train.total_steps = {total}, or no update ever "
            f"runs, got {hp['learning_starts']}"
        )
    held = min(hp["buffer_size"], total)
    if hp["batch_size"] > held:
        raise ConfigError(
            f"algo.batch_size: must be <= the transitions the run will hold, "
            f"min(algo.buffer_size, train.total_steps) = {held}, got {hp['batch_size']}"
        )


def _spaces(cfg: Any) -> tuple[int, int]:
    """(observation size, action size) of the config's env."""
    if cfg.is_gym:
        from lab.server.gym_env import env_spaces

        obs, act = env_spaces(cfg.env.id)
        return int(obs.shape[0]), int(act.shape[0])
    return observation_size(cfg.lidar.beams, cfg.env.previous_action, cfg.env.previous_scan), 2


def _mlp_params(sizes: list[int]) -> int:
    return sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def memory_need(cfg: Any) -> dict[str, int]:
    """Bytes the run's agent reserves: ``{"algo.buffer_size": ..., "algo.hidden": ...}`` (the
    replay buffer, 0 for PPO; the networks with their gradients, optimiser state and targets)."""
    hp = _hparams(cfg)
    obs, act = _spaces(cfg)
    hidden = list(hp["hidden"])
    actor = _mlp_params([obs, *hidden, 2 * act])
    critics = hp.get("n_critics", 1) * _mlp_params([obs + act, *hidden, 1])
    nets = (actor + critics) * _COPIES_PER_PARAM * _FLOAT
    buffer = hp.get("buffer_size", 0) * (2 * obs + act + 2) * _FLOAT
    return {"algo.buffer_size": buffer, "algo.hidden": nets}


def machine_memory() -> int:
    """This machine's physical memory in bytes."""
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory(cfg: Any, available: int | None = None) -> None:
    """Refuse a config whose agent needs more memory than ``available`` (default: this
    machine's), naming the key that takes the most."""
    available = machine_memory() if available is None else available
    need = memory_need(cfg)
    if sum(need.values()) > available:
        key = max(need, key=need.__getitem__)
        what = "the replay buffer" if key == "algo.buffer_size" else "the networks"
        raise ConfigError(
            f"{key}: {what} would need {need[key] / 2**30:.1f} GiB, more than this machine's "
            f"{available / 2**30:.1f} GiB of memory"
        )


def check_group_memory(cfg: Any, seeds: int, available: int | None = None) -> None:
    """Refuse ``seeds`` batched seeds of ``cfg`` (one process holds all their agents) when
    together they need more memory than ``available`` (default: this machine's); a
    ParameterError naming ``seeds``."""
    from lab.server.errors import ParameterError

    available = machine_memory() if available is None else available
    need = seeds * sum(memory_need(cfg).values())
    if need > available:
        raise ParameterError(
            "seeds", f"{seeds} batched seeds would need {need / 2**30:.1f} GiB together, more "
            f"than this machine's {available / 2**30:.1f} GiB of memory (batch fewer seeds)",
        )  # fmt: skip
