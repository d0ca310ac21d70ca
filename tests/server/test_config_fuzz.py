"""Fuzzing experiment files: any TOML text or table is either a config that then trains (a run
folder, a few real training steps, a checkpoint) or a ConfigError — never another exception.
The generators mostly use the real keys with plausible values, so that a fair share is valid,
and mix in wrong types, extremes, NaN, unknown keys and broken TOML."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lab.server import ConfigError, ExperimentConfig, TrainHooks, create_run, train_run
from lab.server.toml_io import dumps_toml
from lab.sim import WorldError

JUNK = st.one_of(st.text(max_size=4), st.booleans(), st.floats(allow_nan=True), st.just([1, "a"]))


def ints(low: int, high: int) -> st.SearchStrategy:
    return st.one_of(*[st.integers(low, high)] * 4, st.integers(), JUNK)


def floats(low: float, high: float) -> st.SearchStrategy:
    return st.one_of(*[st.floats(low, high)] * 4, st.floats(allow_nan=True), JUNK)


def table(fields: dict[str, st.SearchStrategy]) -> st.SearchStrategy:
    return st.fixed_dictionaries({}, optional={**fields, "typo": JUNK})


ALGO_NAMES = st.sampled_from(["sac", "td3", "ddpg", "ppo", "sac", "a2c"])
CONFIG = st.fixed_dictionaries(
    {},
    optional={
        "name": st.one_of(st.text(max_size=6), JUNK),
        "world": st.one_of(
            st.fixed_dictionaries({"preset": st.sampled_from(["empty", "cluttered", "nowhere"])}),
            st.fixed_dictionaries({"preset": st.just("random"), "seed": ints(-1, 5)}),
            st.fixed_dictionaries(
                {
                    "inline": st.fixed_dictionaries(
                        {
                            "arena": st.fixed_dictionaries(
                                {"width": floats(0.5, 30), "height": floats(0.5, 5)}
                            )
                        }
                    )
                }
            ),
            st.fixed_dictionaries({"path": st.sampled_from(["missing.json", "/etc/passwd", "."])}),
            table({"preset": JUNK, "path": JUNK}),
        ),
        "robot": table(
            {
                "preset": st.sampled_from(["burger", "waffle_pi", "r2d2"]),
                "allow_reverse": st.one_of(st.booleans(), JUNK),
            }
        ),
        "lidar": table(
            {
                "beams": ints(0, 64),
                "fov": floats(0.1, 7.0),
                "range_min": floats(0.0, 1.0),
                "range_max": floats(0.5, 8.0),
                "noise_std": floats(0.0, 0.2),
            }
        ),
        "env": st.one_of(
            table(
                {
                    "max_episode_steps": ints(0, 50),
                    "dt": floats(0.01, 1.5),
                    "goal_radius": floats(0.0, 1.0),
                    "previous_action": st.booleans(),
                }
            ),
            st.fixed_dictionaries({"id": st.sampled_from(["Pendulum-v1", "NoSuch-v0"])}),
        ),
        "reward": table(
            {
                "preset": st.sampled_from(["default", "geodesic", "sparse", "x"]),
                "weights": st.dictionaries(
                    st.sampled_from(["goal", "time", "speed"]), floats(-5, 5), max_size=2
                ),
            }
        ),
        "algo": st.fixed_dictionaries(
            {"name": ALGO_NAMES},
            optional={
                "hidden": st.one_of(st.lists(ints(1, 16), max_size=3), JUNK),
                "learning_starts": ints(0, 300),
                "batch_size": ints(0, 300),
                "buffer_size": ints(0, 10_000),
                "learning_rate": floats(1e-5, 1e-2),
                "gamma": floats(0.0, 1.2),
                "n_steps": ints(0, 100),
                "tau": floats(0, 1),
                "typo": JUNK,
            },
        ),
        "train": st.fixed_dictionaries(
            {"total_steps": ints(0, 400)},
            optional={
                "num_envs": ints(0, 3),
                "seed": ints(-1, 3),
                "eval_every": ints(0, 200),
                "eval_episodes": ints(0, 2),
                "checkpoint_every": ints(0, 200),
                "log_every": ints(0, 100),
                "eval_worlds": st.lists(
                    st.sampled_from(["empty", "nope", "missing.json"]), max_size=2
                ),
            },
        ),
    },
)


class StopAfter:
    """A stop event set after ``n`` checks: a few real training steps, then a clean stop."""

    def __init__(self, n: int) -> None:
        self.left = n

    def is_set(self) -> bool:
        self.left -= 1
        return self.left < 0


def trains(cfg: ExperimentConfig) -> None:
    with tempfile.TemporaryDirectory() as runs:
        try:
            run = create_run(cfg, runs_dir=runs)
            result = train_run(run, hooks=TrainHooks(stop_event=StopAfter(20)))
        except (
            WorldError
        ):  # the robot does not fit the world (reset refuses it, see test_world_fuzz)
            return
        assert result.status in ("finished", "stopped")
        assert run.checkpoints() and math.isfinite(result.step)


def accepted_or_config_error(data: dict) -> None:
    try:
        cfg = ExperimentConfig.from_dict(data)
    except ConfigError:
        return
    trains(cfg)


@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(CONFIG)
def test_a_config_table_trains_or_is_a_config_error(data: dict) -> None:
    accepted_or_config_error(data)


@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(CONFIG, st.integers(0, 200), st.text(max_size=8))
def test_any_toml_text_trains_or_is_a_config_error(data: dict, cut: int, noise: str) -> None:
    """A valid file's TOML, cut short and spliced with noise, read from disk as `lab train`
    reads it."""
    try:
        text = dumps_toml(data)
    except (TypeError, ValueError):
        text = repr(data)
    text = text[:cut] + noise + text[cut:] if noise else text
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "exp.toml"
        path.write_text(text, encoding="utf-8")
        try:
            cfg = ExperimentConfig.from_toml(path)
        except ConfigError:
            return
    trains(cfg)
