"""Real (tiny) studies: trials train the engine's runs, report intermediate evaluations, get
pruned when they are bad or diverge, and the report writes a best.toml that `lab train` runs.
Each sampler and pruner `lab tune` offers drives a real study here."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from lab.cli import main
from lab.server import Run, list_runs, load_config
from lab.server.tune import TuneSettings, load_experiment, tune

SEARCH = """
"algo.learning_rate" = { type = "float", low = 1e-4, high = 1e-2, log = true }
"reward.weights.progress" = { type = "float", low = 1.0, high = 50.0 }
"""


def quick(exp: Path, tmp_path: Path, study: str, **overrides: Any) -> TuneSettings:
    """A tiny study in tmp_path: scored by mean return (success is rare this early), no pruning."""
    return TuneSettings(
        **{
            "experiment": str(exp),
            "study": study,
            "storage": f"sqlite:///{tmp_path}/optuna.db",
            "objective": "mean_return",
            "pruner": "none",
            "runs_dir": str(tmp_path / "runs"),
            **overrides,
        }
    )


def trials(settings: TuneSettings) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name=settings.study, storage=settings.storage).trials


def enqueue(settings: TuneSettings, *params: dict[str, Any]) -> None:
    """Create the study and queue trials with fixed parameters (run first, in this order)."""
    study = optuna.create_study(
        study_name=settings.study, storage=settings.storage, direction="maximize"
    )
    for p in params:
        study.enqueue_trial(p)


def test_three_trial_study_report_and_best_toml_for_lab_train(
    write_experiment, tmp_path: Path, capsys
) -> None:
    exp = write_experiment(SEARCH)
    s = quick(exp, tmp_path, "s3")
    where = ["--study", s.study, "--storage", s.storage]
    tune_args = ["--trials", "3", "--seed", "5", "--objective", "mean_return", "--pruner", "none"]
    assert main(["tune", str(exp), *tune_args, "--runs-dir", s.runs_dir, *where]) == 0

    study = optuna.load_study(study_name="s3", storage=s.storage)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    for t in study.trials:
        assert sorted(t.intermediate_values) == [100, 200]
        assert t.value == t.intermediate_values[200]  # the final evaluation scores the trial
        assert t.user_attrs["seed"] == 5 + t.number  # base seed + trial number
        run_dir = Path(t.user_attrs["run_dir"])
        assert run_dir.parent == Path(s.runs_dir).resolve()
        evals = Run(run_dir).evals()  # the objective is the evaluations' mean_return
        assert dict(zip(evals["step"], evals["mean_return"], strict=True)) == t.intermediate_values
        assert set(t.params) == {"algo.learning_rate", "reward.weights.progress"}
    assert len({t.params["algo.learning_rate"] for t in study.trials}) == 3

    best_toml = tmp_path / "best.toml"
    capsys.readouterr()
    assert main(["tune", "--report", *where, "-o", str(best_toml)]) == 0
    out = capsys.readouterr().out
    assert "maximize mean_return; trials: complete 3" in out
    assert "best trials:" in out and "parameter importances:" in out
    for key in ("algo.learning_rate", "reward.weights.progress"):
        assert out.count(key) == 2  # a table column and an importance row
    importances = optuna.importance.get_param_importances(study)
    assert math.isclose(sum(importances.values()), 1.0)

    best = study.best_trial
    cfg = load_config(best_toml)
    assert cfg.algo.hparams["learning_rate"] == best.params["algo.learning_rate"]
    assert cfg.reward.weights["progress"] == best.params["reward.weights.progress"]
    assert cfg.algo.hparams["n_steps"] == 50 and cfg.world.preset == "empty"
    assert cfg.train.seed == best.user_attrs["seed"] != load_config(exp).train.seed
    assert f"its train.seed = {cfg.train.seed}, so `lab train`" in best_toml.read_text()
    assert main(["train", str(best_toml), "--runs-dir", str(tmp_path / "again")]) == 0
    (rerun,) = list_runs(tmp_path / "again")  # the best trial, repeated exactly
    assert rerun.evals().equals(Run(best.user_attrs["run_dir"]).evals())


def test_median_pruner_prunes_bad_reward_shaping(write_experiment, tmp_path: Path) -> None:
    # A time penalty of -50 per step makes a trial's return far worse at every evaluation.
    search = '"reward.weights.time" = { type = "categorical", choices = [0.0, -50.0] }'
    exp = write_experiment(search)
    s = quick(exp, tmp_path, "prune", trials=3, pruner="median", startup_trials=1)
    enqueue(s, *({"reward.weights.time": w} for w in (0.0, -50.0, -50.0)))
    final = tune(s)
    assert (final.complete, final.pruned, final.failed) == (1, 2, 0)
    good, *bad = trials(s)
    assert good.state == TrialState.COMPLETE and sorted(good.intermediate_values) == [100, 200]
    for t in bad:
        assert t.state == TrialState.PRUNED
        assert list(t.intermediate_values) == [100] and t.user_attrs["pruned_at_step"] == 100
        assert t.intermediate_values[100] < good.intermediate_values[100]


def test_diverged_trial_is_pruned_and_recorded_and_the_study_goes_on(
    write_experiment, tmp_path: Path
) -> None:
    # Rewards of 1e30 overflow SAC's critic loss within its first updates.
    search = '"reward.weights.progress" = { type = "categorical", choices = [30.0, 1e30] }'
    s = quick(write_experiment(search, algo="sac"), tmp_path, "div", trials=2)
    enqueue(s, {"reward.weights.progress": 1e30}, {"reward.weights.progress": 30.0})
    final = tune(s)
    assert (final.complete, final.pruned, final.failed) == (1, 1, 0)
    diverged, after = trials(s)
    assert diverged.state == TrialState.PRUNED and "pruned_at_step" not in diverged.user_attrs
    attrs = diverged.user_attrs
    assert attrs["diverged"] is True and attrs["diverged_step"] >= 50  # SAC's learning_starts
    run = Run(attrs["run_dir"])
    assert run.id == attrs["run_id"] and run.status()["status"] == "diverged"
    step, metric = attrs["diverged_step"], attrs["diverged_metric"]
    assert f"step {step}: {metric} = " in run.status()["error"]  # the loss that went NaN/inf
    assert after.state == TrialState.COMPLETE and sorted(after.intermediate_values) == [100, 200]
    assert after.user_attrs["seed"] == 1 and "diverged" not in after.user_attrs


def test_random_sampler_draws_the_trials(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH, total_steps=100)
    s = quick(exp, tmp_path, "random", trials=2, sampler="random", seed=7, startup_trials=1)
    assert tune(s).complete == 2
    space = load_experiment(exp).space

    def draw(trial: optuna.Trial) -> float:
        space.sample(trial)
        return 0.0

    # what Optuna's RandomSampler seeded with the base seed draws (TPE would model trial 1)
    reference = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=7))
    reference.optimize(draw, n_trials=2)
    assert [t.params for t in trials(s)] == [t.params for t in reference.trials]


def test_cmaes_sampler_models_after_its_startup_trials(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH, total_steps=100)
    s = quick(exp, tmp_path, "cmaes", trials=2, sampler="cmaes", startup_trials=1)
    assert tune(s).complete == 2
    startup, modelled = trials(s)
    assert "cma:generation" not in startup.system_attrs  # random, like the start of TPE
    assert modelled.system_attrs["cma:generation"] == 0  # asked of the CMA-ES optimiser


def test_halving_pruner_prunes_bad_reward_shaping(write_experiment, tmp_path: Path) -> None:
    # The median test's space. Successive halving sets its rungs from the first completed
    # trial, so the second one records the first rung and the third, bad, one is cut there.
    search = '"reward.weights.time" = { type = "categorical", choices = [0.0, -50.0] }'
    exp = write_experiment(search, total_steps=100)
    s = quick(exp, tmp_path, "halving", trials=3, pruner="halving")
    enqueue(s, *({"reward.weights.time": w} for w in (0.0, 0.0, -50.0)))
    final = tune(s)
    assert (final.complete, final.pruned, final.failed) == (2, 1, 0)
    *good, bad = trials(s)
    assert [t.state for t in good] == [TrialState.COMPLETE] * 2
    assert bad.state == TrialState.PRUNED and bad.user_attrs["pruned_at_step"] == 50
    assert list(bad.intermediate_values) == [50]


def test_timeout_stops_starting_new_trials(write_experiment, tmp_path: Path) -> None:
    s = quick(write_experiment(SEARCH), tmp_path, "t", trials=50, timeout=4.0)
    final = tune(s)
    started = time.time() - final.elapsed_s  # when the command's clock started
    done = trials(s)
    assert 1 <= final.done == len(done) < 50
    # no trial starts after the deadline (give or take its sampling); the one running then is
    # finished, not cut off
    assert all(t.datetime_start.timestamp() <= started + 4.0 + 1.0 for t in done)
    assert all(t.state == TrialState.COMPLETE for t in done)


def test_same_seed_same_trials(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH, total_steps=100)
    results = []
    for name in ("a", "b"):
        s = quick(exp, tmp_path, name, trials=2, seed=7)
        tune(s)
        results.append([(t.params, t.value, t.user_attrs["seed"]) for t in trials(s)])
    assert results[0] == results[1]
    assert [seed for _, _, seed in results[0]] == [7, 8]
    assert results[0][0][0] != results[0][1][0]


LANE_EXPERIMENT = """
name = "lane"
[world.inline]
version = 1
name = "lane"
procedural = false
arena = { width = 3.0, height = 3.0 }
obstacles = []
start = { x = -0.6, y = 0.0, yaw = 0.0 }
goal = { x = 0.5, y = 0.0 }
[env]
max_episode_steps = 150
[algo]
name = "sac"
hidden = [16, 16]
learning_starts = 100
batch_size = 32
[train]
total_steps = 2000
num_envs = 4
checkpoint_every = 200
eval_every = 100
eval_episodes = 1
stop_at_success = 0.5
[search]
"train.eval_every" = { type = "categorical", choices = [100, 1000] }
"""


def test_time_to_success_ranks_the_faster_trial_first(tmp_path: Path) -> None:
    # On this lane a tiny SAC reaches the goal for a few hundred steps only (see
    # tests/server/test_warm_start.py): evaluating every 100 steps sees it and stops there;
    # every 1000 steps misses it for good.
    exp = tmp_path / "lane.toml"
    exp.write_text(LANE_EXPERIMENT)
    s = quick(exp, tmp_path, "tts", trials=2, objective="time_to_success")
    optuna.create_study(study_name=s.study, storage=s.storage, direction="minimize")
    enqueue_into = optuna.load_study(study_name=s.study, storage=s.storage)
    for every in (1000, 100):
        enqueue_into.enqueue_trial({"train.eval_every": every})
    tune(s)
    slow, fast = trials(s)
    assert fast.user_attrs["reached_success"] and not slow.user_attrs["reached_success"]
    rates = Run(fast.user_attrs["run_dir"]).evals()["success_rate"]
    assert rates.iloc[-1] >= 0.5 and (rates.iloc[:-1] < 0.5).all()  # stopped at the threshold
    assert Run(slow.user_attrs["run_dir"]).evals()["step"].iloc[-1] == 2000
    assert 0 < fast.value < slow.value
    study = optuna.load_study(study_name=s.study, storage=s.storage)
    assert study.direction == optuna.study.StudyDirection.MINIMIZE
    assert study.best_trial.number == fast.number
