"""Experiment configs: the validated model behind every TOML file, UI form and tuning trial.

One `ExperimentConfig` says everything a run needs — world, robot, LiDAR, episode settings,
reward, algorithm hyper-parameters and the training schedule — so a run folder's `config.toml`
reproduces the run. Every table rejects unknown keys, and every error is one line that names the
dotted key and what is allowed (`ConfigError`, a `ValueError`, so the CLI prints it cleanly).

With `env.id` the experiment runs a Gymnasium env instead of the navigation env
(lab.server.gym_env): then only the env, algorithm and schedule apply, and navigation settings
given explicitly are errors.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from pathlib import Path
from typing import Any

from pydantic import (
    Field,
    ValidationError,
)

from lab.algos import ALGORITHMS, BATCHED_ALGORITHMS, resolve_device
from lab.server.config_errors import describe_error
from lab.server.config_sections import (
    AlgoConfig,
    ConfigError,
    EnvConfig,
    LidarConfig,
    RewardConfig,
    RobotConfig,
    Section,
    TrainConfig,
    WorldConfig,
)
from lab.server.gym_env import (
    NAV_ONLY_KEYS,
    NAV_ONLY_TABLES,
    check_env_id,
    make_env,
    make_vec_env,
    nav_only_settings,
)
from lab.server.hparam_checks import check_hparam
from lab.server.toml_io import dumps_toml
from lab.server.trainable import check_schedule
from lab.sim import (
    REWARD_PRESETS,
    REWARD_TERMS,
    ROBOTS,
    LidarSpec,
    NavEnv,
    NavSpec,
    NavVecEnv,
    ObservationSpec,
    World,
    WorldError,
)


def read_toml(path: Path) -> dict[str, Any]:
    """The tables of a TOML experiment file, or one clear error naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"experiment file not found: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML: {err}") from None


class ExperimentConfig(Section):
    """A whole experiment. Build with `load_config`, `from_dict` or `with_overrides`."""

    name: str | None = None
    world: WorldConfig = Field(default_factory=WorldConfig)
    robot: RobotConfig = Field(default_factory=RobotConfig)
    lidar: LidarConfig = Field(default_factory=LidarConfig)
    env: EnvConfig = Field(default_factory=EnvConfig)
    reward: RewardConfig = Field(default_factory=RewardConfig)
    algo: AlgoConfig = Field(default_factory=AlgoConfig)
    train: TrainConfig = Field(default_factory=TrainConfig)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], base_dir: str | Path | None = None, stored: bool = False
    ) -> ExperimentConfig:
        """Validate a plain dict (TOML tables, UI form values); paths are relative to base_dir.

        ``stored``: the dict is one the engine wrote (a checkpoint's config, a run folder's
        config.toml), which spells out every setting; a navigation config there without
        ``env.obs_version`` predates versioned observation specs and was trained on version 1.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"config must be a table/dict, got {type(data).__name__}")
        if stored:
            data = _legacy_observation(data)
        try:
            cfg = cls.model_validate(data)
        except ValidationError as err:
            raise ConfigError(describe_error(err, cls)) from None
        if cfg.is_gym:
            cfg._check_gym_env()
        else:
            cfg._resolve_paths(Path(base_dir) if base_dir is not None else Path.cwd())
            cfg._check_against_sim()
        cfg._check_against_algos()
        check_schedule(cfg)  # a combination under which no update would ever run
        return cfg

    @classmethod
    def from_toml(cls, path: str | Path, stored: bool = False) -> ExperimentConfig:
        """Read and validate a TOML experiment file (``stored``: see ``from_dict``).

        A ``[search]`` table declares `lab tune`'s search space (lab.server.tune reads it); it
        is not part of the experiment itself, so training the same file ignores it.
        """
        path = Path(path)
        data = read_toml(path)
        data.pop("search", None)
        try:
            return cls.from_dict(data, base_dir=path.parent, stored=stored)
        except ConfigError as err:
            raise ConfigError(f"{path}: {err}") from None

    def with_overrides(self, overrides: dict[str, Any]) -> ExperimentConfig:
        """A copy with dotted keys replaced, e.g. {"algo.lr": 1e-3, "reward.weights.goal": 50}.

        Only the settings this config was given are carried over (the rest take their defaults
        again, so the values are the same): defaults must not count as given, or switching a
        config to a Gymnasium env (``{"env.id": "Pendulum-v1"}``) would refuse its [world].
        """
        data = self._plain(exclude_unset=True)
        for key, value in overrides.items():
            parts = key.split(".")
            node = data
            for i, part in enumerate(parts[:-1]):
                child = node.setdefault(part, {})
                if not isinstance(child, dict):
                    raise ConfigError(f"{'.'.join(parts[: i + 1])}: is a value, not a table")
                node = child
            node[parts[-1]] = value
        return ExperimentConfig.from_dict(data)

    # -- serialisation ------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (algo hyper-parameters flat next to `name`), every
        setting written out; a Gymnasium config leaves out the navigation settings, and its
        env's time limit unless one was given, so the dict validates again."""
        data = self._plain(exclude_unset=False)
        if not self.is_gym:
            return data
        for name in NAV_ONLY_TABLES:
            data.pop(name, None)
        for table, keys in NAV_ONLY_KEYS.items():
            for key in keys:
                data[table].pop(key, None)
        if "max_episode_steps" not in self.env.model_fields_set:
            data["env"].pop("max_episode_steps")
        return data

    def _plain(self, exclude_unset: bool) -> dict[str, Any]:
        """model_dump in the TOML layout (None values left out: TOML has no null)."""
        data = self.model_dump(exclude_none=True, exclude_unset=exclude_unset)
        if "algo" in data:
            algo = data["algo"]
            data["algo"] = {"name": algo["name"], **algo["hparams"]}
        return data

    def to_toml(self) -> str:
        """TOML text that `load_config` reads back into an equal config."""
        return dumps_toml(self.to_dict())

    def resolved(self) -> ExperimentConfig:
        """A self-contained copy: worlds given by path are inlined (what a run folder stores)."""
        data = self.to_dict()
        if self.world.path is not None:
            data["world"] = {"inline": self.make_world().to_dict()}
        if self.train.eval_worlds:
            data["train"]["eval_worlds"] = [
                World.resolve(w).to_dict() if _is_file(w) else w for w in self.train.eval_worlds
            ]
        return ExperimentConfig.from_dict(data)

    # -- what the engine builds from it -------------------------------------------------------

    @property
    def is_gym(self) -> bool:
        """True when the experiment runs a Gymnasium env (`env.id`), not the navigation env."""
        return self.env.id is not None

    def make_train_envs(self, num_envs: int, seed: int):
        """The vector env training steps: a NavVecEnv in the training world, or
        ``gymnasium.make_vec(env.id)`` (both NEXT_STEP autoreset)."""
        if self.is_gym:
            return make_vec_env(self.env.id, num_envs, seed, self._gym_time_limit())
        return NavVecEnv(
            num_envs=num_envs,
            worlds=self.make_world(),
            seed=seed,
            shortest_path=False,  # only evaluation (SPL) needs the planner; skip it per reset
            **self.env_kwargs(),
        )

    def make_eval_env(self, world=None):
        """One env as evaluation and playback drive it: a NavEnv in ``world`` (default: the
        training world) with the planner on, or ``gymnasium.make(env.id)``, which has no
        world."""
        if self.is_gym:
            if world is not None:
                raise ValueError(f"env.id = {self.env.id!r} is a Gymnasium env: it has no world")
            return make_env(self.env.id, self._gym_time_limit())
        return NavEnv(world=world if world is not None else self.make_world(), **self.env_kwargs())

    def make_eval_vec_env(self, num_envs: int, world=None):
        """``num_envs`` envs as evaluation drives them, in one NavVecEnv without autoreset
        (each env reset alone, by its episode): ``make_eval_env``'s NavEnv, batched."""
        if self.is_gym:
            raise ValueError(f"env.id = {self.env.id!r} is a Gymnasium env: evaluate it env by env")
        return NavVecEnv(
            num_envs=num_envs,
            worlds=world if world is not None else self.make_world(),
            autoreset_mode="disabled",
            **self.env_kwargs(),
        )

    def _gym_time_limit(self) -> int | None:
        """env.max_episode_steps when the experiment gave it, else None (the env's own)."""
        given = "max_episode_steps" in self.env.model_fields_set
        return self.env.max_episode_steps if given else None

    def make_world(self):
        """The training World (lab.sim): `WorldConfig.make`."""
        return self.world.make()

    def make_eval_worlds(self) -> list:
        """The evaluation worlds: `train.eval_worlds`, or the training world when empty."""
        if not self.train.eval_worlds:
            return [self.make_world()]
        return [World.resolve(w) for w in self.train.eval_worlds]

    def nav_spec(self) -> NavSpec:
        """The lab.sim NavSpec of the navigation env this config builds (everything but the
        world): the reward is the preset's weights with the config's overrides on top."""
        weights = dict(REWARD_PRESETS[self.reward.preset])
        weights.update(self.reward.weights)
        return NavSpec(
            robot=self.robot.preset,
            allow_reverse=self.robot.allow_reverse,
            lidar_beams=self.lidar.beams,
            lidar_fov=self.lidar.fov,
            lidar_range=(self.lidar.range_min, self.lidar.range_max),
            lidar_noise_std=self.lidar.noise_std,
            reward=weights,
            max_episode_steps=self.env.max_episode_steps,
            dt=self.env.dt,
            goal_radius=self.env.goal_radius,
            previous_action=self.env.previous_action,
            obs_version=self.env.obs_version,
            goal_range=self.env.goal_range,
            speed_error=self.robot.speed_error,
            randomize_perturbations=self.env.randomize_perturbations,
            previous_scan=self.env.previous_scan,
        )

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for NavEnv / NavVecEnv (everything but the world):
        ``nav_spec().kwargs()``."""
        return self.nav_spec().kwargs()

    def observation_spec(self):
        """The lab.sim ObservationSpec of the navigation env this config builds (None for a
        Gymnasium env, whose observation is its own)."""
        if self.is_gym:
            return None
        lidar = self.lidar
        arena = self.make_world().arena
        return ObservationSpec.build(
            LidarSpec(lidar.beams, lidar.fov, lidar.range_min, lidar.range_max),
            self.env.obs_version,
            self.env.goal_range,
            self.env.previous_action,
            math.hypot(arena.width, arena.height),
            self.env.previous_scan,
        )

    # -- checks that need the lower layers ----------------------------------------------------

    def _resolve_paths(self, base: Path) -> None:
        if self.world.path is not None:
            self.world.path = str((base / self.world.path).resolve())
        if not self.train.eval_worlds:
            return  # assigning [] would mark eval_worlds as given (see with_overrides)
        self.train.eval_worlds = [
            str((base / w).resolve()) if _is_file(w) else w for w in self.train.eval_worlds
        ]

    def _check_against_sim(self) -> None:
        _choice("robot.preset", self.robot.preset, ROBOTS)
        _choice("reward.preset", self.reward.preset, REWARD_PRESETS)
        for term in self.reward.weights:
            _choice("reward.weights", term, REWARD_TERMS, what="term")
        if self.world.preset is not None:
            _choice("world.preset", self.world.preset, World.presets())
        try:
            self.make_world()
        except WorldError as err:
            raise ConfigError(f"world: {err}") from None
        except OSError as err:
            raise ConfigError(f"world.path: cannot read {self.world.path}: {err}") from None
        for i, w in enumerate(self.train.eval_worlds):
            try:
                World.resolve(w)
            except (WorldError, OSError) as err:
                raise ConfigError(f"train.eval_worlds[{i}]: {err}") from None

    def _check_gym_env(self) -> None:
        """Check the env id, then refuse navigation settings given explicitly."""
        check_env_id(self.env.id)
        nav = nav_only_settings(self)
        if nav:
            raise ConfigError(
                f"{nav[0]}: applies to the navigation env only, not to "
                f"env.id = {self.env.id!r} (remove it)"
            )

    def _check_against_algos(self) -> None:
        _choice("algo.name", self.algo.name, ALGORITHMS)
        if self.train.batched_seeds and self.algo.name not in BATCHED_ALGORITHMS:
            raise ConfigError(
                f"train.batched_seeds: batches {', '.join(BATCHED_ALGORITHMS)} only, "
                f"not algo.name = {self.algo.name!r}"
            )
        agent = ALGORITHMS[self.algo.name]
        hints = typing.get_type_hints(agent.Config)
        fields = {f.name: f for f in dataclasses.fields(agent.Config)}
        for key, value in self.algo.hparams.items():
            if key not in agent.defaults:
                raise ConfigError(
                    f"algo.{key}: unknown hyper-parameter for {self.algo.name} "
                    f"(allowed: {', '.join(sorted(agent.defaults))})"
                )
            self.algo.hparams[key] = check_hparam(f"algo.{key}", value, fields[key], hints[key])


def load_config(path: str | Path) -> ExperimentConfig:
    """Read and validate a TOML experiment file (same as `ExperimentConfig.from_toml`)."""
    return ExperimentConfig.from_toml(path)


def train_device(name: str, key: str = "train.device"):
    """The torch.device for a device setting, or a ConfigError naming ``key`` when this
    machine does not have it (lab.algos.resolve_device)."""
    try:
        return resolve_device(name)
    except ValueError as err:
        raise ConfigError(f"{key}: {err}") from None


def _legacy_observation(data: dict[str, Any]) -> dict[str, Any]:
    """A stored navigation config without ``env.obs_version``, marked as version 1."""
    env = data.get("env")
    env = env if isinstance(env, dict) else {}
    if env.get("id") is not None or "obs_version" in env:
        return data
    return {**data, "env": {**env, "obs_version": 1}}


def _is_file(spec: str | dict[str, Any]) -> bool:
    """True when an eval_worlds entry names a world file (World.resolve's rule: a string that is
    not a preset name)."""
    return isinstance(spec, str) and spec not in World.presets()


def _choice(key: str, value: str, allowed, what: str = "value") -> None:
    if value not in allowed:
        raise ConfigError(
            f"{key}: unknown {what} {value!r} (allowed: {', '.join(sorted(allowed))})"
        )
