"""``NavVecEnv`` — B navigation envs stepped together by one compiled call per step."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from lab.sim.core import OUTCOMES
from lab.sim.env import _OPTION_KEYS, action_space, check_actions, observation_space
from lab.sim.kernels import OUT_COLLISION, OUT_GOAL, OUT_NONE, OUT_TIMEOUT
from lab.sim.nav_spec import DEFAULT_SPEC, NavSpec
from lab.sim.observation import ObservationSpec
from lab.sim.render import draw_env
from lab.sim.rewards import TERM_NAMES
from lab.sim.robot import RobotSpec
from lab.sim.world import World

OUTCOME_ARRAY = np.array(OUTCOMES, dtype=object)
WorldLike = str | Path | Mapping[str, Any] | World


class NavVecEnv(gym.vector.VectorEnv):
    """B independent ``NavEnv``s (each with its own world and RNG) in one batch.

    Given the same seeds it behaves exactly like B single envs: ``reset(seed=s)`` seeds env i
    with ``s + i`` (a list seeds each env), as Gymnasium's own vector envs do; the constructor's
    ``seed`` is used by a first ``reset()`` that passes none.

    ``worlds`` is one world for all envs or a list of B (default "cluttered"); ``world``,
    NavEnv's name for one world, is accepted too, so ``gymnasium.make_vec`` can pass NavEnv's
    kwargs. ``reset`` ``options`` (``start``, ``goal``, ``world``) apply to every env being
    reset; ``options["reset_mask"]`` (bool[B]) resets only some envs. ``start`` and ``goal``
    may also be a list of B (one per env, each a pose dict or None; entries of envs not being
    reset are ignored): B episodes from B places in one call.

    Autoreset (``autoreset_mode``), Gymnasium's semantics:

    * ``NEXT_STEP`` (default): the step that ends an episode returns its true last
      observation; the *next* ``step`` ignores that env's action, resets it, and returns the
      first observation of the new episode with reward 0 and terminated = truncated = False.
    * ``SAME_STEP``: an ending env is reset within the same step; the returned observation is
      the new episode's first, the last one is in ``infos["final_obs"]`` (object array) and
      the last info in ``infos["final_info"]``, both masked by ``"_final_obs"``/``"_final_info"``.
    * ``DISABLED``: envs are never reset by ``step``; call ``reset(options={"reset_mask": m})``.
      Here ``step(actions, active=m)`` steps only the envs with ``m[i]``: the others keep their
      state exactly (reward 0, no outcome), so a batch of episodes of different lengths costs
      only the steps each one takes (what lab.server's stress map does).

    ``autoreset_mode`` takes the enum or its value or name in any case ("next_step").
    Actions must be finite: a NaN or inf anywhere is a ValueError naming it.

    Infos are dicts of arrays with ``"_key"`` masks: ``ranges`` [B, n] (m), ``path_length``,
    ``shortest_path``, ``distance_to_goal`` [B], ``pose`` [B, 3], ``reward_terms`` {term: [B]}
    and ``outcome``, an object array set (and masked True) where an episode ended this step.
    """

    def __init__(
        self,
        num_envs: int = 1,
        worlds: WorldLike | Sequence[WorldLike] | None = None,
        seed: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        robot: str | RobotSpec = DEFAULT_SPEC.robot,
        lidar_beams: int = DEFAULT_SPEC.lidar_beams,
        lidar_fov: float = DEFAULT_SPEC.lidar_fov,
        lidar_range: tuple[float, float] = DEFAULT_SPEC.lidar_range,
        lidar_noise_std: float = DEFAULT_SPEC.lidar_noise_std,
        reward: str | Mapping[str, float] = DEFAULT_SPEC.reward,
        max_episode_steps: int | None = DEFAULT_SPEC.max_episode_steps,
        dt: float = DEFAULT_SPEC.dt,
        goal_radius: float = DEFAULT_SPEC.goal_radius,
        allow_reverse: bool = DEFAULT_SPEC.allow_reverse,
        shortest_path: bool = True,
        previous_action: bool = DEFAULT_SPEC.previous_action,
        obs_version: int = DEFAULT_SPEC.obs_version,
        goal_range: float = DEFAULT_SPEC.goal_range,
        speed_error: float = DEFAULT_SPEC.speed_error,
        randomize_perturbations: bool = DEFAULT_SPEC.randomize_perturbations,
        previous_scan: bool = DEFAULT_SPEC.previous_scan,
        render_mode: str | None = None,
        world: WorldLike | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: must be a positive integer, got {num_envs!r}")
        self.autoreset_mode = parse_autoreset_mode(autoreset_mode)
        self.num_envs = num_envs
        self.nav_spec = NavSpec(
            robot=robot,
            allow_reverse=allow_reverse,
            lidar_beams=lidar_beams,
            lidar_fov=lidar_fov,
            lidar_range=lidar_range,
            lidar_noise_std=lidar_noise_std,
            reward=reward,
            max_episode_steps=max_episode_steps,
            dt=dt,
            goal_radius=goal_radius,
            previous_action=previous_action,
            obs_version=obs_version,
            goal_range=goal_range,
            speed_error=speed_error,
            randomize_perturbations=randomize_perturbations,
            previous_scan=previous_scan,
        )
        self.sim = self.nav_spec.build_sim(num_envs, shortest_path)
        if world is not None and worlds is not None:
            raise ValueError("world: give either world (NavEnv's name) or worlds, not both")
        worlds = world if world is not None else worlds if worlds is not None else "cluttered"
        if isinstance(worlds, Sequence) and not isinstance(worlds, str):
            if len(worlds) != num_envs:
                raise ValueError(f"worlds: got {len(worlds)} worlds for num_envs={num_envs}")
            resolved = [World.resolve(w) for w in worlds]
        else:
            resolved = [World.resolve(worlds)] * num_envs
        self.sim.worlds[:] = resolved
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {
            "autoreset_mode": self.autoreset_mode,
            "render_modes": ["rgb_array"],
            "render_fps": 1.0 / float(dt),
        }
        self._paths: list[list[tuple[float, float]]] = [[] for _ in range(num_envs)]
        self.single_observation_space = observation_space(
            self.sim.lidar.beams, previous_action, previous_scan
        )
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.beam_angles = self.sim.angles.astype(np.float32)
        self._seed = seed
        self._rngs: list[np.random.Generator] | None = None
        self._needs_reset = np.zeros(num_envs, dtype=np.bool_)
        self._all = np.ones(num_envs, dtype=np.bool_)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", self._all), dtype=np.bool_)
        if mask.shape != (self.num_envs,):
            raise ValueError(
                f"options.reset_mask: must be bool[{self.num_envs}], got shape {mask.shape}"
            )
        unknown = set(options) - _OPTION_KEYS
        if unknown:
            raise ValueError(f"options.{sorted(unknown)[0]}: unknown; allowed {_OPTION_KEYS}")
        if seed is None and self._rngs is None:
            seed = self._seed
        if seed is not None or self._rngs is None:
            seeds = _env_seeds(seed, self.num_envs)
            self._rngs = [
                seeding.np_random(seeds[i])[0] if mask[i] or self._rngs is None else self._rngs[i]
                for i in range(self.num_envs)
            ]
        idx = np.flatnonzero(mask).tolist()
        per_env = {
            k: v for k, v in options.items() if k in ("start", "goal") and isinstance(v, list)
        }
        for key, values in per_env.items():
            if len(values) != self.num_envs:
                raise ValueError(
                    f"options.{key}: a list must hold {self.num_envs} entries, got {len(values)}"
                )
        each = (
            [options | {k: v[i] for k, v in per_env.items()} for i in idx] if per_env else options
        )
        self.sim.reset_envs(idx, [self._rngs[i] for i in idx], each)
        self._restart_paths(idx)
        self._needs_reset[mask] = False
        return self.sim.obs.copy(), self._infos(np.zeros(self.num_envs, dtype=np.int8))

    def step(
        self, actions: np.ndarray, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Gymnasium's vector step; ``active`` (bool[B], DISABLED autoreset only) steps only
        those envs, leaving the others as they are."""
        if self._rngs is None:
            raise RuntimeError("reset() must be called before step()")
        sim = self.sim
        actions = np.ascontiguousarray(check_actions(actions, (self.num_envs, 2)))
        if active is not None:
            if self.autoreset_mode != AutoresetMode.DISABLED:
                raise ValueError(
                    "active: only with autoreset_mode Disabled (else autoreset decides)"
                )
            active = np.asarray(active, dtype=np.bool_)
            if active.shape != (self.num_envs,):
                raise ValueError(f"active: must be bool[{self.num_envs}], got shape {active.shape}")
        elif self.autoreset_mode == AutoresetMode.NEXT_STEP and self._needs_reset.any():
            active = ~self._needs_reset
            idx = np.flatnonzero(self._needs_reset).tolist()
            sim.reset_envs(idx, [self._rngs[i] for i in idx], {})
            self._restart_paths(idx)
        else:
            active = self._all
        sim.step(actions, active, self._rngs)
        if self.render_mode is not None:
            for i in np.flatnonzero(active).tolist():
                self._paths[i].append(sim.pose(i)[:2])
        codes = np.where(active, sim.outcomes, OUT_NONE).astype(np.int8)
        rewards = np.where(active, sim.rewards, 0.0)
        terminated = (codes == OUT_GOAL) | (codes == OUT_COLLISION)
        truncated = codes == OUT_TIMEOUT
        done = terminated | truncated
        obs = sim.obs.copy()
        infos = self._infos(codes)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i]
            final_info = infos
            idx = np.flatnonzero(done).tolist()
            sim.reset_envs(idx, [self._rngs[i] for i in idx], {})
            self._restart_paths(idx)
            obs = sim.obs.copy()
            infos = self._infos(codes)
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        self._needs_reset = (
            done
            if self.autoreset_mode == AutoresetMode.NEXT_STEP
            else np.zeros(self.num_envs, dtype=np.bool_)
        )
        return obs, rewards, terminated, truncated, infos

    def _restart_paths(self, idx: list[int]) -> None:
        if self.render_mode is not None:
            for i in idx:
                self._paths[i] = [self.sim.pose(i)[:2]]

    def render(self) -> tuple[np.ndarray, ...] | None:
        """With ``render_mode="rgb_array"``: one top-down frame per env (as ``NavEnv.render``
        draws it), as Gymnasium's vector envs return them; else None."""
        if self.render_mode is None:
            return None
        if self._rngs is None:
            raise RuntimeError("reset() must be called before render()")
        return tuple(self.render_env(i) for i in range(self.num_envs))

    def render_env(self, i: int) -> np.ndarray:
        """Env i's frame (uint8[H, W, 3]); needs ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            raise ValueError("render_env: the env was made with render_mode=None")
        return draw_env(self.sim, i, self.worlds[i], self._paths[i])

    def _infos(self, codes: np.ndarray) -> dict[str, Any]:
        sim, every = self.sim, self._all.copy()
        st, all_terms = sim.state.copy(), sim.terms.T.copy()  # one copy each, then views
        ended = codes > 0
        outcome = np.full(self.num_envs, None, dtype=object)
        outcome[ended] = OUTCOME_ARRAY[codes[ended]]
        terms: dict[str, Any] = {n: all_terms[k] for k, n in enumerate(TERM_NAMES)}
        terms.update({f"_{n}": every for n in TERM_NAMES})
        return {
            "outcome": outcome,
            "_outcome": ended,
            "ranges": sim.ranges.copy(),
            "_ranges": every,
            "path_length": st[:, 6],
            "_path_length": every,
            "shortest_path": sim.shortest.copy(),
            "_shortest_path": every,
            "distance_to_goal": st[:, 5],
            "_distance_to_goal": every,
            "pose": st[:, :3],
            "_pose": every,
            "reward_terms": terms,
            "_reward_terms": every,
        }

    @property
    def observation_spec(self) -> ObservationSpec:
        """What each observation entry means (the same for every env of the batch)."""
        return self.sim.observation_spec()

    @property
    def worlds(self) -> list[World]:
        """The world each env simulates (this episode's layout for procedural worlds)."""
        return [e or w for e, w in zip(self.sim.episode_worlds, self.sim.worlds, strict=True)]

    def set_world(self, i: int, world: WorldLike) -> None:
        """Swap env i's world between steps, keeping its robot and goal where they are."""
        self.sim.set_world(i, World.resolve(world))


def parse_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """The enum, or its value or name in any case and with or without underscores
    ("NextStep", "next_step", "NEXT_STEP", "nextstep"); else a ValueError listing them."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        key = mode.replace("_", "").replace("-", "").lower()
        for m in AutoresetMode:
            if key in (m.value.lower(), m.name.replace("_", "").lower()):
                return m
    allowed = ", ".join(repr(m.value) for m in AutoresetMode)
    raise ValueError(f"autoreset_mode: must be an AutoresetMode or one of {allowed}, got {mode!r}")


def _env_seeds(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed: expected {n} seeds, got {len(seeds)}")
    return seeds
