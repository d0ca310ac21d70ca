"""`lab tune` on the command line: its defaults (storage, study name), the progress bar and
summary it prints, and a one-line error for a bad --objective."""

from __future__ import annotations

import re
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from lab.cli import main
from lab.server.tune import DEFAULT_STORAGE, OBJECTIVES

SEARCH = '"algo.learning_rate" = { type = "float", low = 1e-4, high = 1e-2, log = true }'


def test_defaults_progress_bar_and_summary(
    write_experiment, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    # no --storage, no --study: runs/optuna.db (relative to the working directory) and the
    # experiment's name; a good trial, then a bad one that the median pruner cuts
    search = '"reward.weights.time" = { type = "categorical", choices = [0.0, -50.0] }'
    exp = write_experiment(search, total_steps=100)
    monkeypatch.chdir(tmp_path)
    db = tmp_path / "runs" / "optuna.db"
    db.parent.mkdir()
    ahead = optuna.create_study(study_name="tiny", storage=f"sqlite:///{db}", direction="maximize")
    ahead.enqueue_trial({"reward.weights.time": 0.0})
    ahead.enqueue_trial({"reward.weights.time": -50.0})
    args = ["--trials", "2", "--objective", "mean_return", "--startup-trials", "1"]
    assert main(["tune", str(exp), *args]) == 0
    assert DEFAULT_STORAGE == "sqlite:///runs/optuna.db"
    assert optuna.get_all_study_names(f"sqlite:///{db}") == ["tiny"]
    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{db}")
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.PRUNED]
    best = f"{study.best_value:.4g}"
    out, err = capsys.readouterr()
    bar = [line.strip() for line in re.split(r"[\r\n]", err) if line.startswith("tune tiny:")]
    shown = [  # what the bar said: before the first trial, after each, and at the end
        r"\| 0/2 \[.*, pruned 0 failed 0 best - ETA \?\]",
        rf"\| 1/2 \[.*, pruned 0 failed 0 best {re.escape(best)} ETA \d+s\]",
        rf"\| 2/2 \[.*, pruned 1 failed 0 best {re.escape(best)} ETA 0s\]",
    ]
    for pattern in shown:
        assert any(re.search(pattern, line) for line in bar), (pattern, bar)
    assert re.search(shown[-1], bar[-1])
    assert out.splitlines() == [
        f"study 'tiny': 2/2 trials (complete 1, pruned 1, failed 0), best {best} (trial 0), ETA 0s",
        f"results: lab tune --report --study tiny --storage {DEFAULT_STORAGE}",
    ]


def test_bad_objective_is_one_line_naming_the_flag(
    write_experiment, tmp_path: Path, capsys
) -> None:
    storage = tmp_path / "o.db"
    args = ["--objective", "speed", "--storage", f"sqlite:///{storage}"]
    assert main(["tune", str(write_experiment(SEARCH)), *args]) == 2
    allowed = ", ".join(OBJECTIVES)
    assert capsys.readouterr().err.strip() == (
        f"lab tune: error: --objective: must be one of {allowed} (an evaluation metric), "
        "got 'speed'"
    )
    assert not storage.exists()  # refused before any storage is opened
