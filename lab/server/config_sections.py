"""The tables of an experiment config (`[world]`, `[robot]`, `[lidar]`, `[env]`, `[reward]`,
`[algo]`, `[train]`), each a strict pydantic model that rejects unknown keys; `config.py`
assembles them into `ExperimentConfig` and turns validation errors into `ConfigError`s.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    field_validator,
    model_validator,
)


class ConfigError(ValueError):
    """A config value is invalid; the message names the dotted key and the allowed values."""


class Section(BaseModel):
    """A config table: unknown keys are errors, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class WorldConfig(Section):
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


class RobotConfig(Section):
    """The robot preset (lab.sim ROBOTS) and whether it may drive backwards."""

    preset: str = "burger"
    allow_reverse: bool = False


class LidarConfig(Section):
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


class EnvConfig(Section):
    """Episode settings: time limit in steps, control period (s), goal radius (m), and whether
    the observation ends with the previous action (false: n + 3 entries instead of n + 5)."""

    max_episode_steps: int = Field(default=500, ge=1, le=100_000)
    dt: float = Field(default=0.1, gt=0.0, le=1.0)
    goal_radius: float = Field(default=0.3, gt=0.0, le=5.0)
    previous_action: StrictBool = True


class RewardConfig(Section):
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


class AlgoConfig(Section):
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


class TrainConfig(Section):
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
