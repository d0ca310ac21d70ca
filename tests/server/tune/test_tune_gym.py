"""`lab tune` on a Gymnasium env: scored by mean return unless told otherwise, the default
search space without reward weights, and objectives the env does not measure refused."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest
from optuna.study import StudyDirection
from optuna.trial import TrialState

from lab.cli import main
from lab.server import Run
from lab.server.tune import SearchSpaceError, default_search_table, load_experiment

# No [search] table: SAC's default space, less the warm-ups (>= 1000) the budget cannot train
# (lab.server.tune.defaults): the trials act randomly for 300 steps, then learn for 100.
PENDULUM = """
name = "pend"
[env]
id = "Pendulum-v1"
[algo]
name = "sac"
learning_starts = 300
[train]
total_steps = 400
eval_every = 200
checkpoint_every = 200
eval_episodes = 2
"""


def test_two_trials_on_pendulum_maximise_mean_return_by_default(tmp_path: Path, capsys) -> None:
    exp = tmp_path / "pend.toml"
    exp.write_text(PENDULUM)
    storage = f"sqlite:///{tmp_path}/optuna.db"
    args = ["tune", str(exp), "--trials", "2", "--pruner", "none", "--storage", storage]
    assert main([*args, "--runs-dir", str(tmp_path / "runs")]) == 0
    assert "best -" in capsys.readouterr().out  # a (negative) mean return, not a success rate

    study = optuna.load_study(study_name="pend", storage=storage)
    assert study.user_attrs["objective"] == "mean_return"
    assert study.direction == StudyDirection.MAXIMIZE
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    searched = set(study.user_attrs["search_space"])
    # the default space less learning_starts, none of whose choices (>= 1000) fits 400 steps
    assert searched == set(default_search_table("sac", reward=False)) - {"algo.learning_starts"}
    assert not any(key.startswith("reward.") for key in searched)
    for t in study.trials:
        evals = Run(t.user_attrs["run_dir"]).evals()
        assert dict(zip(evals["step"], evals["mean_return"], strict=True)) == (
            t.intermediate_values
        )
        assert t.value == t.intermediate_values[400] < 0


@pytest.mark.parametrize("objective", ["success_rate", "spl", "collision_rate"])
def test_an_objective_a_gym_env_does_not_measure_is_one_line(objective, tmp_path: Path, capsys):
    exp = tmp_path / "pend.toml"
    exp.write_text(PENDULUM)
    storage = f"sqlite:///{tmp_path}/optuna.db"
    args = ["--objective", objective, "--storage", storage, "--runs-dir", str(tmp_path / "runs")]
    assert main(["tune", str(exp), *args]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"lab tune: error: --objective: {objective} is not measured on Gymnasium env "
        "'Pendulum-v1' (use mean_return or timeout_rate)\n"
    )
    assert not (tmp_path / "optuna.db").exists() and not (tmp_path / "runs").exists()


def test_searching_reward_weights_of_a_gym_env_is_refused(tmp_path: Path) -> None:
    exp = tmp_path / "pend.toml"
    exp.write_text(PENDULUM + '[search]\n"reward.weights.goal" = { type = "float", low = 1.0, '
                   "high = 2.0 }\n")  # fmt: skip
    with pytest.raises(SearchSpaceError, match=r"^\[search\] reward.weights.goal = 1.0: reward: "
                       r"applies to the navigation env only"):  # fmt: skip
        load_experiment(exp)
