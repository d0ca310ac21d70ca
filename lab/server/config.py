"""Experiment configs: the validated model behind every TOML file, UI form and tuning trial.

One `ExperimentConfig` says everything a run needs — world, robot, LiDAR, episode settings,
reward, algorithm hyper-parameters and the training schedule — so a run folder's `config.toml`
reproduces the run. Every table rejects unknown keys, and every error is one line that names the
dotted key and what is allowed (`ConfigError`, a `ValueError`, so the CLI prints it cleanly).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationError,
    field_validator,
    model_validator,
)

from lab.server.toml_io import dumps_toml


class ConfigError(ValueError):
    """A config value is invalid; the message names the dotted key and the allowed values."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class WorldConfig(_Section):
    """Where the training world comes from: one of a preset, a JSON file or an inline dict."""

    preset: str | None = None
    seed: int | None = Field(default=None, ge=0)
    path: str | None = None
    inline: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> WorldConfig:
        given = [k for k in ("preset", "path", "inline") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give exactly one of preset, path, inline (got {', '.join(given)})")
        if not given:
            self.preset = "cluttered"
        return self


class RobotConfig(_Section):
    """The robot preset (lab.sim ROBOTS) and whether it may drive backwards."""

    preset: str = "burger"
    allow_reverse: bool = False


class LidarConfig(_Section):
    """The simulated LiDAR: beam count, field of view (rad), range limits (m), range noise (m)."""

    beams: int = Field(default=36, ge=1, le=1080)
    fov: float = Field(default=2 * math.pi, gt=0.0, le=2 * math.pi + 1e-9)
    range_min: float = Field(default=0.12, ge=0.0, le=10.0)
    range_max: float = Field(default=3.5, gt=0.0, le=100.0)
    noise_std: float = Field(default=0.0, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> LidarConfig:
        if self.range_min >= self.range_max:
            raise ValueError(
                f"range_min must be < range_max, got {self.range_min} >= {self.range_max}"
            )
        return self


class EnvConfig(_Section):
    """Episode settings: time limit in steps, control period (s), goal radius (m), and whether
    the observation ends with the previous action (false: n + 3 entries instead of n + 5)."""

    max_episode_steps: int = Field(default=500, ge=1, le=100_000)
    dt: float = Field(default=0.1, gt=0.0, le=1.0)
    goal_radius: float = Field(default=0.3, gt=0.0, le=5.0)
    previous_action: StrictBool = True


class RewardConfig(_Section):
    """A reward preset (lab.sim REWARD_PRESETS) with optional per-term weight overrides."""

    preset: str = "default"
    weights: dict[str, float] = Field(default_factory=dict)

    @field_validator("weights")
    @classmethod
    def _finite(cls, weights: dict[str, float]) -> dict[str, float]:
        for term, w in weights.items():
            if not math.isfinite(w):
                raise ValueError(f"weight of {term!r} must be finite, got {w}")
        return weights


class AlgoConfig(_Section):
    """The algorithm's registry name plus the hyper-parameters that differ from its defaults.

    In TOML the hyper-parameters sit next to `name` in the `[algo]` table; here they are
    collected into `hparams` and checked against `ALGORITHMS[name].defaults` (key and type).
    """

    name: str = "sac"
    hparams: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _collect(cls, data: Any) -> Any:
        if isinstance(data, dict) and "hparams" not in data:
            data = dict(data)
            name = data.pop("name", "sac")
            return {"name": name, "hparams": data}
        return data


class TrainConfig(_Section):
    """The training schedule: budget, parallel envs, seed, checkpoint/eval/log intervals."""

    total_steps: int = Field(default=100_000, ge=1, le=10**10)
    num_envs: int = Field(default=1, ge=1, le=1024)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    checkpoint_every: int = Field(default=10_000, ge=1)
    eval_every: int = Field(default=10_000, ge=1)
    eval_episodes: int = Field(default=20, ge=0, le=100_000)
    eval_seed: int = Field(default=10_000, ge=0, le=2**31 - 1)
    eval_worlds: list[str | dict[str, Any]] = Field(default_factory=list)
    save_replay_buffer: bool = False
    log_every: int = Field(default=1_000, ge=1)


def read_toml(path: Path) -> dict[str, Any]:
    """The tables of a TOML experiment file, or one clear error naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"experiment file not found: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML: {err}") from None


class ExperimentConfig(_Section):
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
        cls, data: dict[str, Any], base_dir: str | Path | None = None
    ) -> ExperimentConfig:
        """Validate a plain dict (TOML tables, UI form values); paths are relative to base_dir."""
        if not isinstance(data, dict):
            raise ConfigError(f"config must be a table/dict, got {type(data).__name__}")
        try:
            cfg = cls.model_validate(data)
        except ValidationError as err:
            raise ConfigError(_describe(err, data)) from None
        cfg._resolve_paths(Path(base_dir) if base_dir is not None else Path.cwd())
        cfg._check_against_sim()
        cfg._check_against_algos()
        return cfg

    @classmethod
    def from_toml(cls, path: str | Path) -> ExperimentConfig:
        """Read and validate a TOML experiment file.

        A ``[search]`` table declares `lab tune`'s search space (lab.server.tune reads it); it
        is not part of the experiment itself, so training the same file ignores it.
        """
        path = Path(path)
        data = read_toml(path)
        data.pop("search", None)
        try:
            return cls.from_dict(data, base_dir=path.parent)
        except ConfigError as err:
            raise ConfigError(f"{path}: {err}") from None

    def with_overrides(self, overrides: dict[str, Any]) -> ExperimentConfig:
        """A copy with dotted keys replaced, e.g. {"algo.lr": 1e-3, "reward.weights.goal": 50}."""
        data = self.to_dict()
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
        """Plain dict in the TOML layout (algo hyper-parameters flat next to `name`)."""
        data = self.model_dump(exclude_none=True)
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
        data["train"]["eval_worlds"] = [
            _load_world(w).to_dict() if isinstance(w, str) and not _is_preset(w) else w
            for w in self.train.eval_worlds
        ]
        return ExperimentConfig.from_dict(data)

    # -- what the engine builds from it -------------------------------------------------------

    def make_world(self):
        """The training World (lab.sim)."""
        from lab.sim import World

        w = self.world
        if w.preset is not None:
            return World.preset(w.preset, seed=w.seed)
        if w.path is not None:
            return World.from_json(Path(w.path))
        return World.from_dict(w.inline)

    def make_eval_worlds(self) -> list:
        """The evaluation worlds: `train.eval_worlds`, or the training world when empty."""
        if not self.train.eval_worlds:
            return [self.make_world()]
        return [_load_world(w) for w in self.train.eval_worlds]

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for NavEnv / NavVecEnv (everything but the world)."""
        from lab.sim import REWARD_PRESETS

        weights = dict(REWARD_PRESETS[self.reward.preset])
        weights.update(self.reward.weights)
        return {
            "robot": self.robot.preset,
            "allow_reverse": self.robot.allow_reverse,
            "lidar_beams": self.lidar.beams,
            "lidar_fov": self.lidar.fov,
            "lidar_range": (self.lidar.range_min, self.lidar.range_max),
            "lidar_noise_std": self.lidar.noise_std,
            "reward": weights,
            "max_episode_steps": self.env.max_episode_steps,
            "dt": self.env.dt,
            "goal_radius": self.env.goal_radius,
            "previous_action": self.env.previous_action,
        }

    # -- checks that need the lower layers ----------------------------------------------------

    def _resolve_paths(self, base: Path) -> None:
        if self.world.path is not None:
            self.world.path = str((base / self.world.path).resolve())
        self.train.eval_worlds = [
            str((base / w).resolve()) if isinstance(w, str) and not _is_preset(w) else w
            for w in self.train.eval_worlds
        ]

    def _check_against_sim(self) -> None:
        from lab.sim import REWARD_PRESETS, REWARD_TERMS, ROBOTS, World, WorldError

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
                _load_world(w)
            except (WorldError, OSError) as err:
                raise ConfigError(f"train.eval_worlds[{i}]: {err}") from None

    def _check_against_algos(self) -> None:
        from lab.algos import ALGORITHMS

        _choice("algo.name", self.algo.name, ALGORITHMS)
        defaults = ALGORITHMS[self.algo.name].defaults
        for key, value in self.algo.hparams.items():
            if key not in defaults:
                raise ConfigError(
                    f"algo.{key}: unknown hyper-parameter for {self.algo.name} "
                    f"(allowed: {', '.join(sorted(defaults))})"
                )
            self.algo.hparams[key] = _coerce_like(f"algo.{key}", value, defaults[key])


def load_config(path: str | Path) -> ExperimentConfig:
    """Read and validate a TOML experiment file (same as `ExperimentConfig.from_toml`)."""
    return ExperimentConfig.from_toml(path)


def _is_preset(name: str) -> bool:
    return not name.endswith(".json") and "/" not in name and "\\" not in name


def _load_world(spec: str | dict[str, Any]):
    from lab.sim import World

    if isinstance(spec, dict):
        return World.from_dict(spec)
    if _is_preset(spec):
        return World.preset(spec)
    return World.from_json(Path(spec))


def _choice(key: str, value: str, allowed, what: str = "value") -> None:
    if value not in allowed:
        raise ConfigError(
            f"{key}: unknown {what} {value!r} (allowed: {', '.join(sorted(allowed))})"
        )


_UNIT_INTERVAL = {"gamma", "tau", "gae_lambda"}


def _coerce_like(key: str, value: Any, default: Any) -> Any:
    """Check a hyper-parameter against its default's type (ints may stand in for floats)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(value, bool):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{key}: must be an integer, got {value!r}")
        if default > 0 and value <= 0:
            raise ConfigError(f"{key}: must be > 0, got {value}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{key}: must be finite, got {value}")
        if default > 0 and value <= 0:
            raise ConfigError(f"{key}: must be > 0, got {value}")
        if key.rsplit(".", 1)[-1] in _UNIT_INTERVAL and not 0.0 < value <= 1.0:
            raise ConfigError(f"{key}: must be in (0, 1], got {value}")
        return float(value)
    if isinstance(default, list | tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: must be a list like {list(default)!r}, got {value!r}")
        return list(value)
    if default is None:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ConfigError(f"{key}: must be a number, got {value!r}")
        return value
    if not isinstance(value, type(default)):
        raise ConfigError(f"{key}: must be {type(default).__name__}, got {value!r}")
    return value


_SECTIONS: dict[str, type[BaseModel]] = {
    "world": WorldConfig,
    "robot": RobotConfig,
    "lidar": LidarConfig,
    "env": EnvConfig,
    "reward": RewardConfig,
    "algo": AlgoConfig,
    "train": TrainConfig,
}


def _describe(err: ValidationError, data: dict[str, Any]) -> str:
    """The first pydantic error as one line: dotted key, then the rule and the given value."""
    e = err.errors()[0]
    loc = [str(p) for p in e["loc"] if not str(p).startswith(("function-after", "union"))]
    key = ".".join(loc) or "config"
    if e["type"] == "extra_forbidden":
        model = ExperimentConfig if len(loc) == 1 else _SECTIONS.get(loc[0])
        allowed = ", ".join(model.model_fields) if model is not None else ""
        return f"{key}: unknown key (allowed: {allowed})"
    msg = e["msg"]
    for prefix in ("Value error, ", "Input should be "):
        if msg.startswith(prefix):
            msg = ("must be " if prefix.startswith("Input") else "") + msg[len(prefix) :]
    if e["type"] in ("model_type", "dict_type", "value_error") or "input" not in e:
        return f"{key}: {msg}"
    return f"{key}: {msg}, got {e['input']!r}"
