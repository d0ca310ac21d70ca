"""Stepping a Gymnasium 1.x vector env and turning its output into storable transitions.

Gymnasium 1.x vector envs reset finished sub-envs automatically, in one of two modes
(``envs.metadata["autoreset_mode"]``):

* ``NEXT_STEP`` (the default): the step that returns ``terminated``/``truncated`` returns the
  episode's final observation; the *next* call to ``step`` ignores that env's action, resets it
  and returns the first observation of the new episode with reward 0. That reset step is not a
  transition and must not be learned from — ``valid`` is False there.
* ``SAME_STEP``: the finishing step already returns the new episode's first observation; the
  final observation is in ``infos["final_obs"]``. Every step is a valid transition.

Either way :class:`EnvLoop` hands back, per step, the observation the action was taken in, the
true next observation of that transition, and which entries are valid. It is the one place
that knows the modes: the learn loops pass ``valid`` on in their ``LoopStep``, and whoever
counts episodes or steps (lab.server's Recorder) reads it instead of re-deriving it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv


@dataclass
class Transition:
    """One vector step. ``next_obs`` is the transition's true successor (the final observation
    where an episode ended); ``valid`` is False for NEXT_STEP reset steps."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    valid: np.ndarray
    infos: dict[str, Any]


class EnvLoop:
    """Holds a vector env's current observation and pending autoresets between steps."""

    def __init__(self, envs: VectorEnv) -> None:
        mode = AutoresetMode(envs.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP))
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(
                f"envs: autoreset_mode {mode.value} is not supported; use NEXT_STEP or SAME_STEP"
            )
        self.envs = envs
        self.mode = mode
        self.obs = np.zeros((envs.num_envs, *envs.single_observation_space.shape), np.float32)
        self.reset_pending = np.zeros(envs.num_envs, dtype=bool)

    def reset(self, seed: int) -> None:
        obs, _ = self.envs.reset(seed=seed)
        self.obs = np.asarray(obs, dtype=np.float32)
        self.reset_pending[:] = False

    @property
    def live(self) -> np.ndarray:
        """``[B]`` bool: True where the next ``step``'s action makes a transition from
        :attr:`obs`; False for a NEXT_STEP env whose next step is its reset (the action is
        ignored there). Always all True under SAME_STEP."""
        return ~self.reset_pending

    def step(self, actions: np.ndarray) -> Transition:
        """Step all envs with ``actions`` and advance the current observation."""
        valid = self.live
        obs, rewards, terminated, truncated, infos = self.envs.step(actions)
        obs = np.asarray(obs, dtype=np.float32)
        terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
        if self.mode is AutoresetMode.NEXT_STEP:
            next_obs = obs
            self.reset_pending = terminated | truncated
        else:
            next_obs = obs.copy()
            done = terminated | truncated
            if done.any():
                next_obs[done] = np.stack(infos["final_obs"][done]).astype(np.float32)
        step = Transition(
            self.obs,
            actions,
            np.asarray(rewards, np.float32),
            next_obs,
            terminated,
            truncated,
            valid,
            infos,
        )
        self.obs = obs
        return step

    def state_dict(self) -> dict[str, Any]:
        return {"obs": self.obs.tolist(), "reset_pending": self.reset_pending.tolist()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.obs = np.asarray(state["obs"], dtype=np.float32).reshape(self.obs.shape)
        self.reset_pending = np.asarray(state["reset_pending"], dtype=bool)
