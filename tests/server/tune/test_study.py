"""Optuna plumbing: storage URLs, samplers, pruners, create-or-resume, progress snapshots."""

from __future__ import annotations

import contextlib
import re
import sqlite3
import time
from pathlib import Path

import optuna
import pytest

from lab.cli import main
from lab.server import ExperimentConfig
from lab.server.tune.progress import format_duration, snapshot
from lab.server.tune.report import write_best_config
from lab.server.tune.study import (
    ATTR_BASE_CONFIG,
    ATTR_OBJECTIVE,
    ATTR_SPACE,
    load_study,
    make_pruner,
    make_sampler,
    make_storage,
    open_study,
    storage_url,
)


def test_sqlite_url_creates_its_folder(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/deep/er/optuna.db"
    assert storage_url(url) == url
    assert (tmp_path / "deep" / "er").is_dir()


def test_bare_postgresql_url_uses_an_installed_driver() -> None:
    url = storage_url("postgresql://u@127.0.0.1:5/db")
    assert url.endswith("://u@127.0.0.1:5/db")
    driver = url.split("://")[0]
    module = {"postgresql": "psycopg", "postgresql+psycopg": "psycopg"}.get(driver, "psycopg2")
    pytest.importorskip(module)


@pytest.mark.parametrize("name", ["tpe", "random", "cmaes"])
def test_samplers_are_seeded(name: str) -> None:
    def draws() -> list[float]:
        study = optuna.create_study(sampler=make_sampler(name, seed=3, startup_trials=2))
        study.optimize(lambda t: t.suggest_float("x", -1, 1) ** 2, n_trials=4)
        return [t.params["x"] for t in study.trials]

    assert draws() == draws()


def test_unknown_sampler_and_pruner_are_errors() -> None:
    with pytest.raises(ValueError, match=r"^sampler: must be one of tpe, random, cmaes"):
        make_sampler("grid", seed=0, startup_trials=1)
    with pytest.raises(ValueError, match=r"^pruner: must be one of median, halving, none"):
        make_pruner("hyperband", startup_trials=1)


def test_pruners() -> None:
    assert isinstance(make_pruner("median", 3), optuna.pruners.MedianPruner)
    assert isinstance(make_pruner("halving", 3), optuna.pruners.SuccessiveHalvingPruner)
    assert isinstance(make_pruner("none", 3), optuna.pruners.NopPruner)


def test_open_study_resumes_and_refuses_a_different_objective_or_space(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/o.db"
    attrs = {ATTR_OBJECTIVE: "success_rate", ATTR_SPACE: {"algo.x": {"type": "int"}}}
    study = open_study("s", make_storage(url), direction="maximize", attrs=attrs)
    study.optimize(lambda t: 1.0, n_trials=2)
    again = open_study("s", make_storage(url), direction="maximize", attrs=attrs)
    assert len(again.trials) == 2 and again.user_attrs == attrs
    with pytest.raises(ValueError, match="different objective"):
        open_study("s", url, direction="maximize", attrs={**attrs, ATTR_OBJECTIVE: "spl"})
    with pytest.raises(ValueError, match=r"different \[search\] table"):
        open_study("s", url, direction="maximize", attrs={**attrs, ATTR_SPACE: {}})
    with pytest.raises(ValueError, match="created to maximize"):
        open_study("s", url, direction="minimize", attrs=attrs)


def test_load_study_lists_what_the_storage_holds(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/o.db"
    optuna.create_study(study_name="here", storage=make_storage(url))
    with pytest.raises(ValueError, match=r"no such study .* \(studies there: here\)"):
        load_study("missing", url)


def test_unreachable_storage_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=re.escape("storage: postgresql://nobody@127.0.0.1:1/x")):
        make_storage("postgresql://nobody@127.0.0.1:1/x")


def test_snapshot_counts_this_sessions_trials_and_the_studys_best() -> None:
    study = optuna.create_study(direction="maximize")
    states = [
        ("me", optuna.trial.TrialState.COMPLETE, 0.5),
        ("me", optuna.trial.TrialState.PRUNED, None),
        ("me", optuna.trial.TrialState.FAIL, None),
        ("other", optuna.trial.TrialState.COMPLETE, 0.9),
    ]
    for session, state, value in states:
        trial = optuna.trial.create_trial(
            state=state,
            value=value,
            params={"x": 1.0},
            distributions={"x": optuna.distributions.FloatDistribution(0, 2)},
            user_attrs={"session": session},
            intermediate_values={} if value else {10: 0.1},
        )
        study.add_trial(trial)
    p = snapshot(study, session="me", target=6, started=time.time() - 30)
    assert (p.complete, p.pruned, p.failed, p.done) == (1, 1, 1, 3)
    assert (p.best_value, p.best_trial, p.study_trials) == (0.9, 3, 4)
    assert p.eta_s == pytest.approx(30, abs=2)  # 3 done in 30 s, 3 to go
    assert "3/6 trials (complete 1, pruned 1, failed 1), best 0.9 (trial 3)" in p.summary()
    deadline = snapshot(
        study, session="me", target=6, started=time.time() - 30, deadline=time.time() + 5
    )
    assert deadline.eta_s <= 5


def test_format_duration() -> None:
    assert [format_duration(s) for s in (5, 75, 4000)] == ["5s", "1m15s", "1h06m"]


def test_report_of_a_study_without_completed_trials(tmp_path: Path, capsys) -> None:
    url = f"sqlite:///{tmp_path}/o.db"
    study = open_study("empty", make_storage(url), direction="maximize", attrs={"x": 1})
    study.add_trial(optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL))
    out = tmp_path / "best.toml"
    assert main(["tune", "--report", "--study", "empty", "--storage", url, "-o", str(out)]) == 1
    text = capsys.readouterr().out
    assert "trials: fail 1" in text and "no completed trials yet" in text
    assert "need at least 2 completed trials, have 0" in text
    assert not out.exists()
    with pytest.raises(ValueError, match="has no completed trial yet"):
        write_best_config("empty", url, out)


def test_best_toml_needs_the_best_trials_seed(tmp_path: Path) -> None:
    """best.toml carries the best trial's train.seed; a trial without one (added by hand, not
    run by lab tune) cannot say which seed that is."""
    url = f"sqlite:///{tmp_path}/o.db"
    attrs = {ATTR_BASE_CONFIG: ExperimentConfig().to_dict(), ATTR_SPACE: {}}
    study = open_study("manual", make_storage(url), direction="maximize", attrs=attrs)
    study.add_trial(optuna.trial.create_trial(state=optuna.trial.TrialState.COMPLETE, value=1.0))
    with pytest.raises(ValueError, match="trial 0 of study 'manual' has no seed"):
        write_best_config("manual", url, tmp_path / "best.toml")


def test_a_sqlite_study_file_uses_the_write_ahead_log(tmp_path: Path) -> None:
    """WAL: a commit never waits for readers (the rollback journal let two workers failing
    their trials at once after a SIGTERM wait on each other's locks)."""
    make_storage(f"sqlite:///{tmp_path}/sub/optuna.db")
    with contextlib.closing(sqlite3.connect(tmp_path / "sub" / "optuna.db")) as db:
        assert db.execute("PRAGMA journal_mode").fetchone() == ("wal",)
