"""Named held-out evaluation sets: which worlds, and which perturbations of the env.

A set fixes what a policy is measured on apart from the episodes' seeds: its worlds (fixed
layouts, each a pure function of its seed, none a training world) and settings it imposes on
whatever env the policy was trained with (`overrides`: the episode time limit, LiDAR noise,
speed error). ``lab eval --eval-set NAME`` and `evaluate_set` use them; the episodes are, as
always, ``episode_seed(seed, i)`` in world i mod |worlds|.

* ``random`` — the 100 unseen `random` layouts, ``World.preset("random", seed=900000 + k)``
  (the files of experiments/nav/eval_worlds/random_heldout/); 400-step episodes.
* ``empty``, ``cluttered``, ``moving`` — the preset, random start/goal; 300 steps.
* ``escape`` — the preset's obstacles, random start/goal; 400 steps.
* ``rooms`` — 100 rooms-with-doorways layouts, lab.sim.eval_worlds.rooms_world(700000 + k),
  a family no training world comes from; 500 steps.
* ``large`` — 100 layouts in an arena of twice the side,
  lab.sim.eval_worlds.large_world(800000 + k); 1000 steps.
* ``lidar_noise`` — the 100 unseen `random` layouts, LiDAR noise σ = 0.03 m; 400 steps.
* ``speed_error`` — the 100 unseen `random` layouts, 5 % speed error; 400 steps.

Every set fixes the perturbations too: none but its own (a policy trained with LiDAR noise or
randomised perturbations is measured on clean sensors in ``random``, on exactly σ = 0.03 m in
``lidar_noise``).

The time limits are those the navigation table's rows were measured with (their training
configs'), so a policy's row and its set agree; ``rooms`` and ``large`` get more time for
their longer paths (the large arena's diagonal is 10.7 m, ~50 s at the burger's 0.22 m/s).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from lab.server.config import ConfigError, ExperimentConfig
from lab.server.errors import ParameterError
from lab.sim import World
from lab.sim.eval_worlds import large_world, rooms_world
from lab.sim.lidar import MAX_NOISE_STD
from lab.sim.sim_settings import MAX_SPEED_ERROR

LAYOUTS = 100
RANDOM_SEED = 900_000  # experiments/nav/heldout_worlds.py's
ROOMS_SEED = 700_000
LARGE_SEED = 800_000
LIDAR_NOISE = 0.03  # m
SPEED_ERROR = 0.05


@dataclass(frozen=True)
class EvalSet:
    """A held-out set: ``worlds()`` builds its worlds (deterministically); ``overrides`` are
    ExperimentConfig keys it imposes on the policy's own config (`configure`)."""

    name: str
    description: str
    worlds: Callable[[], list[World]]
    overrides: dict[str, Any]

    def configure(self, config: ExperimentConfig) -> ExperimentConfig:
        """``config`` (a policy's env settings) with this set's settings imposed; a policy
        of a Gymnasium env (no worlds) is a ParameterError naming ``eval_set``."""
        if config.is_gym:
            raise ParameterError(
                "eval_set",
                f"the policy runs Gymnasium env {config.env.id!r}, which has no worlds",
            )
        return config.with_overrides(self.overrides)


def random_heldout() -> list[World]:
    """The 100 unseen `random` layouts, named as experiments/nav/heldout_worlds.py saves them."""
    return [
        dataclasses.replace(
            World.preset("random", seed=RANDOM_SEED + k), name=f"random_heldout_{k:03d}"
        )
        for k in range(LAYOUTS)
    ]


def _preset(name: str, random_pair: bool = False) -> Callable[[], list[World]]:
    def worlds() -> list[World]:
        world = World.preset(name)
        if random_pair:
            world = dataclasses.replace(world, start=None, goal=None, name=f"{name}_random")
        return [world]

    return worlds


def _steps(n: int, **more: Any) -> dict[str, Any]:
    """A set's overrides: its time limit, and its perturbations (none unless given) fixed."""
    return {
        "env.max_episode_steps": n,
        "lidar.noise_std": 0.0,
        "robot.speed_error": 0.0,
        "env.randomize_perturbations": False,
        **more,
    }


EVAL_SETS: dict[str, EvalSet] = {
    s.name: s
    for s in (
        EvalSet("random", "the 100 unseen random layouts", random_heldout, _steps(400)),
        EvalSet("empty", "the empty arena", _preset("empty"), _steps(300)),
        EvalSet("cluttered", "the cluttered preset", _preset("cluttered"), _steps(300)),
        EvalSet(
            "escape", "the escape preset, random start/goal", _preset("escape", True), _steps(400)
        ),
        EvalSet("moving", "the moving-obstacle preset", _preset("moving"), _steps(300)),
        EvalSet(
            "rooms",
            "100 rooms-with-doorways layouts (an unseen family)",
            lambda: [rooms_world(ROOMS_SEED + k) for k in range(LAYOUTS)],
            _steps(500),
        ),
        EvalSet(
            "large",
            "100 layouts in an arena twice the side",
            lambda: [large_world(LARGE_SEED + k) for k in range(LAYOUTS)],
            _steps(1000),
        ),
        EvalSet(
            "lidar_noise",
            f"the random layouts, LiDAR noise sigma {LIDAR_NOISE:g} m",
            random_heldout,
            _steps(400, **{"lidar.noise_std": LIDAR_NOISE}),
        ),
        EvalSet(
            "speed_error",
            f"the random layouts, {SPEED_ERROR:.0%} speed error",
            random_heldout,
            _steps(400, **{"robot.speed_error": SPEED_ERROR}),
        ),
    )
}


def eval_set(name: str) -> EvalSet:
    """The set called ``name``; a ParameterError naming ``eval_set`` and the sets otherwise."""
    if name not in EVAL_SETS:
        raise ParameterError("eval_set", f"unknown set {name!r} (sets: {', '.join(EVAL_SETS)})")
    return EVAL_SETS[name]


def perturb(
    config: ExperimentConfig, lidar_noise: float | None = None, speed_error: float | None = None
) -> ExperimentConfig:
    """``config`` with the LiDAR's range noise (m) and the robot's speed error (a fraction)
    replaced where given; a bad value is a ParameterError naming ``lidar_noise`` or
    ``speed_error`` and its range."""
    changes: dict[str, Any] = {}
    for parameter, key, value, high, unit in (
        ("lidar_noise", "lidar.noise_std", lidar_noise, MAX_NOISE_STD, " m"),
        ("speed_error", "robot.speed_error", speed_error, MAX_SPEED_ERROR, ""),
    ):
        if value is None:
            continue
        if config.is_gym:
            raise ParameterError(
                parameter, f"applies to the navigation env only, not to env.id = {config.env.id!r}"
            )
        try:
            config.with_overrides({key: value})
        except ConfigError:
            raise ParameterError(
                parameter, f"must be a number in [0, {high:g}]{unit}, got {value!r}"
            ) from None
        changes[key] = value
    if changes:  # the given values, every episode (not a training run's per-episode draws)
        changes["env.randomize_perturbations"] = False
    return config.with_overrides(changes) if changes else config
