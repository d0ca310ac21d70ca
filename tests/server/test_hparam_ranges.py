"""Hyper-parameter ranges come from the algorithm's Config fields (lab.algos.hparams), not
from their defaults: 0 is a legitimate warm-up or exploration noise; errors name the key and
the declared range."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from lab.algos import ALGORITHMS
from lab.algos.hparams import Range, declared_range, hparam
from lab.server import ConfigError, ExperimentConfig
from lab.server.hparam_checks import check_hparam


@pytest.mark.parametrize(
    "algo",
    [
        {"name": "sac", "learning_starts": 0},
        {"name": "ddpg", "exploration_noise": 0},
        {"name": "td3", "exploration_noise": 0.0, "policy_noise": 0.0, "noise_clip": 0},
        {"name": "sac", "tau": 1, "gamma": 1.0, "target_entropy": -5.5},
        {"name": "ppo", "ent_coef": 0, "gae_lambda": 0, "gamma": 1, "clip_range_vf": 0.2},
        {"name": "ppo", "log_std_init": -5.0, "gae_lambda": 1.0},
        {"name": "ppo", "log_std_init": 2},
    ],
)
def test_legitimate_edge_values_are_accepted(algo: dict, tiny_dict: dict) -> None:
    # The tiny experiment's schedule (its off-policy one, or a PPO rollout that fits it).
    schedule = {"n_steps": 50, "batch_size": 40} if algo["name"] == "ppo" else tiny_dict["algo"]
    cfg = ExperimentConfig.from_dict({**tiny_dict, "algo": {**schedule, **algo}})
    for key, value in algo.items():
        if key != "name":
            assert cfg.algo.hparams[key] == value


@pytest.mark.parametrize(
    ("algo", "message"),
    [
        ({"name": "sac", "learning_starts": -1}, "algo.learning_starts: must be >= 0, got -1"),
        ({"name": "td3", "exploration_noise": -0.1}, "algo.exploration_noise: must be >= 0"),
        ({"name": "td3", "policy_delay": 0}, "algo.policy_delay: must be > 0, got 0"),
        ({"name": "sac", "tau": 1.5}, "algo.tau: must be in (0, 1], got 1.5"),
        ({"name": "sac", "init_alpha": 0}, "algo.init_alpha: must be > 0, got 0"),
        ({"name": "sac", "hidden": [16, 0]}, "algo.hidden[1]: must be > 0, got 0"),
        (
            {"name": "ppo", "log_std_init": 3.0},
            "algo.log_std_init: must be in [-5.0, 2.0], got 3.0",
        ),
        ({"name": "ppo", "gae_lambda": 1.5}, "algo.gae_lambda: must be in [0, 1], got 1.5"),
        ({"name": "ppo", "n_steps": 0}, "algo.n_steps: must be > 0, got 0"),
        ({"name": "ppo", "ent_coef": -0.01}, "algo.ent_coef: must be >= 0, got -0.01"),
        ({"name": "ppo", "clip_range_vf": 0}, "algo.clip_range_vf: must be > 0, got 0"),
        ({"name": "ppo", "hidden": [64, -1]}, "algo.hidden[1]: must be > 0, got -1"),
        ({"name": "ppo", "gamma": 0}, "algo.gamma: must be in (0, 1], got 0"),
    ],
)
def test_out_of_range_values_name_the_key_and_the_range(algo: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        ExperimentConfig.from_dict({"algo": algo})
    assert str(err.value).startswith(message), str(err.value)


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_every_number_field_declares_its_range(name: str) -> None:
    config = ALGORITHMS[name].Config
    hints = typing.get_type_hints(config)
    for field in dataclasses.fields(config):
        if hints[field.name] is not bool:
            assert declared_range(field) is not None, f"{name}.{field.name} declares no range"


def test_range_contains_and_describes() -> None:
    assert Range(gt=0, le=1).describe() == "in (0, 1]"
    assert Range(ge=0).describe() == ">= 0" and Range(lt=2).describe() == "< 2"
    assert Range().describe() == "a finite number" and not Range().contains(float("inf"))
    assert Range(gt=0, le=1).contains(1) and not Range(gt=0, le=1).contains(0)
    with pytest.raises(ValueError, match="gt or ge"):
        Range(gt=0, ge=0)


def test_hparam_is_a_dataclass_field_with_its_default() -> None:
    @dataclasses.dataclass
    class Config:
        n: int = hparam(3, gt=0)

    assert Config().n == 3
    assert declared_range(dataclasses.fields(Config)[0]) == Range(gt=0)


def test_a_field_that_declares_no_range_is_not_guessed_from_its_default() -> None:
    """A user's own Config field without `hparam` takes any value of its type: the old rule
    (> 0 because the default is > 0) refused legitimate settings."""

    @dataclasses.dataclass
    class Config:
        offset: float = 1.0

    (field,) = dataclasses.fields(Config)
    assert check_hparam("algo.offset", -2, field, float) == -2
    with pytest.raises(ConfigError, match=r"algo\.offset: "):
        check_hparam("algo.offset", "x", field, float)
