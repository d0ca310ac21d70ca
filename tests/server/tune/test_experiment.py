"""Experiment files for tuning: the [search] table is checked against the config before any
trial runs, and every algorithm's default search space is valid for that algorithm."""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.cli import main
from lab.server import ExperimentConfig
from lab.server.tune import SearchSpace, check_space, default_search_table, load_experiment
from lab.server.tune.search_space import SearchSpaceError

LR = '"algo.learning_rate" = { type = "float", low = 1e-4, high = 1e-2, log = true }'


def test_experiment_with_search_table_loads(write_experiment) -> None:
    exp = load_experiment(write_experiment(LR))
    assert exp.declared and exp.space.keys == ["algo.learning_rate"]
    assert exp.config.algo.name == "ppo" and exp.default_study_name == "tiny"


@pytest.mark.parametrize(
    ("search", "message"),
    [
        (
            '"algo.lrr" = { type = "float", low = 0.1, high = 0.2 }',
            "[search] algo.lrr = 0.1: algo.lrr: unknown hyper-parameter for ppo",
        ),
        (
            '"lidar.beams" = { type = "int", low = 0, high = 10 }',
            "[search] lidar.beams = 0: lidar.beams:",
        ),
        (
            '"algo.n_epochs" = { type = "float", low = 2, high = 8 }',
            '[search] algo.n_epochs: the config holds an integer here; use type = "int"',
        ),
        (
            '"reward.weights.speed" = { type = "float", low = 0, high = 1 }',
            "reward.weights: unknown term 'speed'",
        ),
        (
            '"train.seed" = { type = "int", low = 0, high = 9 }',
            "[search] train.seed: set by lab tune itself",
        ),
        (
            '"algo.hidden" = { type = "categorical", choices = [[16, 16], "wide"] }',
            "[search] algo.hidden = 'wide': algo.hidden: must be a list",
        ),
    ],
)
def test_bad_search_declarations_fail_before_any_trial(
    write_experiment, search: str, message: str
) -> None:
    with pytest.raises(SearchSpaceError) as err:
        load_experiment(write_experiment(search))
    assert message in str(err.value)


def test_cli_prints_one_clear_line_for_a_bad_space(
    write_experiment, tmp_path: Path, capsys
) -> None:
    path = write_experiment('"algo.learning_rate" = { type = "float", low = 1.0, high = 0.5 }')
    storage = f"sqlite:///{tmp_path}/o.db"
    assert main(["tune", str(path), "--trials", "1", "--storage", storage]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "lab tune: error: [search] algo.learning_rate: 'low' (1.0) must be < 'high' (0.5)"
    assert not (tmp_path / "runs").exists()


def test_tuning_needs_evaluations(write_experiment) -> None:
    path = write_experiment(LR)
    path.write_text(path.read_text().replace("eval_episodes = 2", "eval_episodes = 0"))
    with pytest.raises(SearchSpaceError, match=r"train\.eval_episodes must be >= 1"):
        load_experiment(path)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "ppo"])
def test_default_spaces_are_valid_for_their_algorithm(algo: str) -> None:
    config = ExperimentConfig.from_dict({"algo": {"name": algo}})
    space = SearchSpace.from_table(default_search_table(algo))
    check_space(config, space)
    assert any(k.startswith("algo.") for k in space.keys)
    assert {"reward.weights.goal", "reward.weights.collision", "reward.weights.progress"} <= set(
        space.keys
    )


def test_missing_search_table_uses_the_default_space(tmp_path: Path) -> None:
    path = tmp_path / "plain.toml"
    path.write_text('[algo]\nname = "td3"\n[train]\neval_episodes = 2\n')
    exp = load_experiment(path)
    assert not exp.declared
    assert exp.space.keys == list(default_search_table("td3"))


@pytest.mark.parametrize(
    "path",
    sorted((Path(__file__).parents[3] / "experiments" / "tune").glob("*.toml")),
    ids=lambda p: p.name,
)
def test_shipped_tuning_experiments_load(path: Path) -> None:
    """Each declares its space; the navigation ones search the reward shaping too (a
    Gymnasium env's reward is its own: searching it is refused)."""
    exp = load_experiment(path)
    searches_reward = any(k.startswith("reward.weights.") for k in exp.space.keys)
    assert exp.declared and searches_reward != exp.config.is_gym
