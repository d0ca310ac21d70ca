"""The tables of an experiment config (`[world]`, `[robot]`, `[lidar]`, `[env]`, `[reward]`,
`[algo]`, `[train]`), each a strict pydantic model that rejects unknown keys; `config.py`
assembles them into `ExperimentConfig` and turns validation errors into `ConfigError`s.

Numbers and booleans are strict about their type: pydantic's lax mode would read the string
"100" as 100 and "no" as False, so a quoted value in a TOML file or a UI form would pass
unnoticed. Integers still accept whole floats (``total_steps = 1e5``) and floats accept ints.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    model_validator,
)

from lab.algos.devices import check_device_name
from lab.sim.lidar import MAX_NOISE_STD
from lab.sim.nav_spec import DEFAULT_SPEC
from lab.sim.observation import MAX_GOAL_RANGE, OBS_VERSIONS
from lab.sim.sim_settings import MAX_SPEED_ERROR
from lab.sim.world import World, WorldError


def check_integer(value: Any) -> int:
    """An int or a whole float; anything else (a string, a bool, 2.5) is an error."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"must be an integer, got {value!r}")
    return value


def check_number(value: Any) -> float:
    """A finite int or float; a string or a bool is an error, not read as a number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"must be finite, got {value!r}")
    return float(value)


Int = Annotated[int, BeforeValidator(check_integer)]
Number = Annotated[float, BeforeValidator(check_number)]
Device = Annotated[str, BeforeValidator(check_device_name)]


MAX_SEED = 2**31 - 1  # the range of every seed: train.seed, train.eval_seed, lab eval --seed
MAX_THREADS = 64  # train.threads: torch intra-op threads (more than cores only waits)


class ConfigError(ValueError):
    """A config value is invalid; the message names the dotted key and the allowed values."""


class Section(BaseModel):
    """A config table: unknown keys are errors, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class WorldConfig(Section):
    """Where the training world comes from: one of a preset, a JSON file or an inline dict.
    ``generator`` (a procedural world only) replaces the world's layout generator
    (lab.sim.layouts ``GENERATORS``), e.g. ``mixed_presets`` on the ``mixed`` preset."""

    preset: str | None = None
    seed: Int | None = Field(default=None, ge=0)
    path: str | None = None
    inline: dict[str, Any] | None = None
    generator: str | None = None

    @model_validator(mode="after")
    def _one_source(self) -> WorldConfig:
        given = [k for k in ("preset", "path", "inline") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give exactly one of preset, path, inline (got {', '.join(given)})")
        if not given:
            self.preset = "cluttered"
        return self

    def make(self) -> World:
        """The World this section names, with ``generator`` in place of its own."""
        if self.preset is not None:
            world = World.preset(self.preset, seed=self.seed)
        elif self.path is not None:
            world = World.from_json(Path(self.path))
        else:
            world = World.from_dict(self.inline)
        if self.generator is None:
            return world
        if not world.procedural:
            raise ConfigError(
                f"world.generator: applies to a procedural world only, not to {world.name!r}"
            )
        try:
            return replace(world, generator=self.generator)
        except WorldError as err:
            raise ConfigError(f"world.{err}") from None


class RobotConfig(Section):
    """The robot preset (lab.sim ROBOTS), whether it may drive backwards, and its speed error
    (a fraction: each step the driven v and ω are the command times factors uniform in
    [1 − e, 1 + e]; 0, the default, drives the command exactly)."""

    preset: str = DEFAULT_SPEC.robot
    allow_reverse: StrictBool = DEFAULT_SPEC.allow_reverse
    speed_error: Number = Field(default=DEFAULT_SPEC.speed_error, ge=0.0, le=MAX_SPEED_ERROR)


class LidarConfig(Section):
    """The simulated LiDAR: beam count, field of view (rad), range limits (m), range noise (m)."""

    beams: Int = Field(default=DEFAULT_SPEC.lidar_beams, ge=1, le=1080)
    fov: Number = Field(default=DEFAULT_SPEC.lidar_fov, gt=0.0, le=2 * math.pi + 1e-9)
    range_min: Number = Field(default=DEFAULT_SPEC.lidar_range[0], ge=0.0, le=10.0)
    range_max: Number = Field(default=DEFAULT_SPEC.lidar_range[1], gt=0.0, le=100.0)
    noise_std: Number = Field(default=DEFAULT_SPEC.lidar_noise_std, ge=0.0, le=MAX_NOISE_STD)

    @model_validator(mode="after")
    def _ordered(self) -> LidarConfig:
        if self.range_min >= self.range_max:
            raise ValueError(
                f"range_min must be < range_max, got {self.range_min} >= {self.range_max}"
            )
        return self


class EnvConfig(Section):
    """Which env, and its episode settings. `id` names a registered Gymnasium env with
    continuous actions (e.g. "Pendulum-v1") to train on instead of the navigation env (None);
    with an id, `max_episode_steps` overrides the env's own time limit only when given, and
    the rest is refused. For the navigation env: time limit in steps, control period (s), goal
    radius (m), whether the observation ends with the previous action (false: n + 3
    entries instead of n + 5), the observation spec version (lab.sim.observation: 2 scales
    the goal distance by the fixed `goal_range` in metres, 1 by the arena's diagonal, as
    checkpoints trained before versioned specs did), and `randomize_perturbations` (true: each
    episode draws its LiDAR noise σ from U[0, lidar.noise_std] and its speed error from
    U[0, robot.speed_error], so one run trains across perturbations; false: the values as
    given), and `previous_scan` (true: the observation ends with the previous step's scan, n
    more entries, so a policy sees how obstacles move)."""

    id: str | None = None
    max_episode_steps: Int = Field(default=DEFAULT_SPEC.max_episode_steps, ge=1, le=100_000)
    dt: Number = Field(default=DEFAULT_SPEC.dt, gt=0.0, le=1.0)
    goal_radius: Number = Field(default=DEFAULT_SPEC.goal_radius, gt=0.0, le=5.0)
    previous_action: StrictBool = DEFAULT_SPEC.previous_action
    obs_version: Int = Field(
        default=DEFAULT_SPEC.obs_version, ge=min(OBS_VERSIONS), le=max(OBS_VERSIONS)
    )
    goal_range: Number = Field(default=DEFAULT_SPEC.goal_range, gt=0.0, le=MAX_GOAL_RANGE)
    randomize_perturbations: StrictBool = DEFAULT_SPEC.randomize_perturbations
    previous_scan: StrictBool = DEFAULT_SPEC.previous_scan


class RewardConfig(Section):
    """A reward preset (lab.sim REWARD_PRESETS) with optional per-term weight overrides."""

    preset: str = DEFAULT_SPEC.reward
    weights: dict[str, Number] = Field(default_factory=dict)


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
    """The training schedule: budget, parallel envs, seed, checkpoint/eval/log intervals.

    ``stop_at_success`` ends the run at the first evaluation whose success rate reaches it
    (navigation only; None trains the whole budget). ``init_from`` starts from a policy's
    weights — a checkpoint file, a run id or a shipped policy name (lab.server.warm_start).
    ``batched_seeds`` trains the seeds of one `lab train --seeds S` (or of a resumed group) in
    one batched learner (every algorithm: lab.server.seed_training) instead of one by one.
    ``device``: where the networks train and evaluate ("auto": CUDA when torch sees a GPU; the
    default "cpu" keeps runs reproducible bit for bit; a missing GPU fails when training
    starts, so a checkpoint trained on a GPU still loads anywhere). ``threads``: torch's
    intra-op threads while the run trains (lab.algos.devices.torch_threads): 1 unless a
    batched group has the machine's cores to itself.
    """

    total_steps: Int = Field(default=100_000, ge=1, le=10**10)
    num_envs: Int = Field(default=1, ge=1, le=1024)
    seed: Int = Field(default=0, ge=0, le=MAX_SEED)
    checkpoint_every: Int = Field(default=10_000, ge=1)
    eval_every: Int = Field(default=10_000, ge=1)
    eval_episodes: Int = Field(default=20, ge=0, le=100_000)
    eval_seed: Int = Field(default=10_000, ge=0, le=MAX_SEED)
    eval_worlds: list[str | dict[str, Any]] = Field(default_factory=list)
    save_replay_buffer: StrictBool = False
    log_every: Int = Field(default=1_000, ge=1)
    stop_at_success: Number | None = Field(default=None, gt=0.0, le=1.0)
    init_from: str | None = Field(default=None, min_length=1)
    device: Device = "cpu"
    batched_seeds: StrictBool = False
    threads: Int = Field(default=1, ge=1, le=MAX_THREADS)
