"""Gymnasium-env mode: the engine trains, evaluates and tunes on a registered Gymnasium env
with continuous actions (``[env] id = "Pendulum-v1"``) instead of the navigation env.

The algorithms are generic over Box spaces, so only the env side differs: the env comes from
`gymnasium.make` / `gymnasium.make_vec` and keeps its own time limit unless the experiment sets
``env.max_episode_steps``. Everything about worlds, the robot, the LiDAR and the reward applies
to the navigation env only; `nav_only_settings` lists what a config set of those, so that a
Gymnasium experiment refuses them instead of silently ignoring them.
"""

from __future__ import annotations

import difflib
from functools import lru_cache
from typing import Any

import numpy as np

from lab.server.config_sections import ConfigError

# Settings that only the navigation env reads: whole tables, then single keys of a table.
NAV_ONLY_TABLES = ("world", "robot", "lidar", "reward")
NAV_ONLY_KEYS = {
    "env": ("dt", "goal_radius", "previous_action", "previous_scan", "obs_version", "goal_range"),
    "train": ("eval_worlds", "stop_at_success"),
}


def nav_only_settings(config: Any) -> list[str]:
    """The navigation-only settings an ExperimentConfig was given explicitly (pydantic's
    ``model_fields_set``: a default does not count), as dotted keys."""
    found = [name for name in NAV_ONLY_TABLES if name in config.model_fields_set]
    for table, keys in NAV_ONLY_KEYS.items():
        given = getattr(config, table).model_fields_set
        found += [f"{table}.{key}" for key in keys if key in given]
    return found


def check_env_id(env_id: str) -> None:
    """ConfigError (one line, naming env.id) unless ``env_id`` is a registered Gymnasium env
    with a 1-D Box observation space and a bounded 1-D Box action space."""
    import gymnasium

    if env_id not in gymnasium.envs.registry:
        close = difflib.get_close_matches(env_id, list(gymnasium.envs.registry), n=1)
        hint = f"did you mean {close[0]}? " if close else ""
        raise ConfigError(
            f"env.id: unknown Gymnasium env {env_id!r} ({hint}give a registered id with "
            "continuous actions, e.g. Pendulum-v1 or InvertedPendulum-v5)"
        )
    observation_space, action_space = env_spaces(env_id)
    for what, space in (("observation", observation_space), ("action", action_space)):
        if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
            raise ConfigError(
                f"env.id: {env_id!r} has {what} space {space}; the algorithms need a 1-D "
                f"Box (continuous {what}s), e.g. Pendulum-v1"
            )
    if not (np.isfinite(action_space.low).all() and np.isfinite(action_space.high).all()):
        raise ConfigError(f"env.id: {env_id!r} has unbounded actions {action_space}")


@lru_cache(maxsize=32)
def env_spaces(env_id: str) -> tuple[Any, Any]:
    """(observation_space, action_space) of a registered env, made once per process: configs
    are validated often (every `with_overrides`, every search-space check) and a MuJoCo env
    takes a while to build."""
    import gymnasium

    try:
        env = gymnasium.make(env_id)
    except (gymnasium.error.Error, ImportError, OSError, TypeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"env.id: cannot make {env_id!r}: {first}") from None
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def make_env(env_id: str, max_episode_steps: int | None) -> Any:
    """One env; ``max_episode_steps`` None keeps the registered time limit."""
    import gymnasium

    return gymnasium.make(env_id, **_time_limit(max_episode_steps))


def make_vec_env(env_id: str, num_envs: int, seed: int, max_episode_steps: int | None) -> Any:
    """``num_envs`` copies stepped in this process (sync: the agents' loop handles Gymnasium's
    NEXT_STEP autoreset); the agent seeds their resets, so the seed here only fixes the
    spaces' own samplers."""
    import gymnasium

    envs = gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="sync", **_time_limit(max_episode_steps)
    )
    envs.action_space.seed(seed)
    envs.observation_space.seed(seed)
    return envs


def _time_limit(max_episode_steps: int | None) -> dict[str, int]:
    return {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
