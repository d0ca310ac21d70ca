"""Stable-Baselines3 adapter: the batched navigation sim as an SB3 ``VecEnv``.

Optional: this module imports ``stable_baselines3`` (and so torch), and nothing else in the
package imports this module, so the simulator never needs SB3. Use it when training with SB3::

    from stable_baselines3 import PPO
    from lab.sb3 import NavSB3VecEnv

    venv = NavSB3VecEnv(num_envs=16, world="cluttered", seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

Every ``step`` is one compiled call for all envs (``NavVecEnv`` in SAME_STEP autoreset, which is
SB3's convention): an env whose episode ends is reset within the step, its last observation
goes to ``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` says the end
was a time limit, and ``infos[i]["is_success"]`` whether it reached the goal (SB3's
``EvalCallback`` and ``VecMonitor`` read these). Every info also has the env's ``outcome``,
``distance_to_goal`` and ``path_length``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from lab.sim import NavVecEnv


class NavSB3VecEnv(VecEnv):
    """``NavVecEnv`` behind SB3's ``VecEnv`` API.

    Built from NavVecEnv's keyword arguments (``num_envs``, ``world``/``worlds``, ``seed``,
    the robot, LiDAR and reward settings, ``render_mode``), or around an existing ``venv``
    made with ``autoreset_mode="SameStep"``. ``seed(s)`` / ``set_options(d)`` apply at the next
    ``reset()``, as SB3's own VecEnvs do; options must be the same for every env (the batch
    resets them together).
    """

    def __init__(self, venv: NavVecEnv | None = None, **kwargs: Any) -> None:
        if venv is None:
            venv = NavVecEnv(**{"autoreset_mode": AutoresetMode.SAME_STEP, **kwargs})
        elif kwargs:
            raise ValueError(f"{sorted(kwargs)[0]}: give either venv or NavVecEnv's arguments")
        if venv.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                f"venv: needs autoreset_mode SameStep (SB3's convention), got "
                f"{venv.autoreset_mode.value}"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.metadata["render_fps"] = venv.metadata["render_fps"]

    # -- the VecEnv contract ---------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options else {}
        if any(o != options for o in self._options):
            raise ValueError("options: NavSB3VecEnv resets every env with the same options")
        obs, infos = self.venv.reset(seed=seeds, options=dict(options) or None)
        self.reset_infos = [self._info(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait: call step_async first")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        ended = infos.get("_final_obs", np.zeros(self.num_envs, dtype=bool))
        final = infos.get("final_info", infos)
        out = []
        for i in range(self.num_envs):
            if ended[i]:
                info = self._info(final, i)
                info["terminal_observation"] = infos["final_obs"][i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["is_success"] = info["outcome"] == "goal"
            else:
                info = self._info(infos, i)
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode is None:
            return [None] * self.num_envs
        return [self.venv.render_env(i) for i in range(self.num_envs)]

    # The batch is one env object: attributes and methods are NavVecEnv's, the same for all.

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        if len(self._indices(indices)) != self.num_envs:
            raise ValueError("set_attr: the batch shares its attributes; set them for all envs")
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    # -- helpers ---------------------------------------------------------------------------------

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices if isinstance(indices, Iterable) else [indices])

    @staticmethod
    def _info(infos: dict[str, Any], i: int) -> dict[str, Any]:
        outcome = infos["outcome"][i] if infos["_outcome"][i] else None
        return {
            "outcome": outcome,
            "distance_to_goal": float(infos["distance_to_goal"][i]),
            "path_length": float(infos["path_length"][i]),
        }
