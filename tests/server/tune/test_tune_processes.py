"""`lab tune` as real processes: resuming after kill -9, `--jobs` workers, and two workers
sharing one study on a real PostgreSQL server (started by .ci/run, or by the test itself)."""

from __future__ import annotations

import glob
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest
import sqlalchemy
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial, TrialState

from lab.cli import main
from lab.server.tune import TuneSettings, runner, tune
from lab.server.tune.study import make_storage, storage_url

SEARCH = '"algo.learning_rate" = { type = "float", low = 1e-4, high = 1e-2, log = true }'
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
QUICK = ("--objective", "mean_return", "--pruner", "none")
CI_POSTGRES = Path(__file__).resolve().parents[3] / ".ci" / "postgres"
PG_INITDB = "/usr/lib/postgresql/*/bin/initdb"  # Debian's layout, where .ci/postgres looks


# `lab tune` whose parent process reads the study's progress without pausing, so that a signal
# nearly always lands inside a read (its open transaction once kept the workers from failing
# their trials on SQLite)
BUSY_PARENT = (
    "import sys; import lab.server.tune.runner as r; r.POLL_S = 0.0; "
    "from lab.cli import main; sys.exit(main())"
)


def lab_tune(exp: Path, *args: str, log: Path, busy_parent: bool = False) -> subprocess.Popen:
    """Start `lab tune` in its own process, its output going to ``log``."""
    entry = ["-c", BUSY_PARENT] if busy_parent else ["-m", "lab.cli"]
    cmd = [sys.executable, *entry, "tune", str(exp), *QUICK, *args]
    with log.open("w") as out:  # the child keeps its own copy of the file descriptor
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def trials_of(study: str, storage: str | RDBStorage) -> list[optuna.trial.FrozenTrial]:
    """The study's trials ([] while it does not exist yet)."""
    store = make_storage(storage) if isinstance(storage, str) else storage
    try:
        return optuna.load_study(study_name=study, storage=store).trials
    except KeyError:
        return []


def test_study_resumes_after_its_process_is_killed(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH)
    storage = f"sqlite:///{tmp_path}/optuna.db"
    common = ["--study", "r", "--storage", storage, "--runs-dir", str(tmp_path / "runs")]
    log = tmp_path / "first.log"
    proc = lab_tune(exp, "--trials", "50", *common, log=log)
    deadline = time.time() + 120
    store = make_storage(storage)
    while not any(t.state == TrialState.COMPLETE for t in trials_of("r", store)):
        assert proc.poll() is None, f"lab tune exited early:\n{log.read_text()}"
        assert time.time() < deadline, f"no trial finished in 120 s:\n{log.read_text()}"
        time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    before = trials_of("r", storage)
    assert all(t.state in (TrialState.COMPLETE, TrialState.RUNNING) for t in before)

    assert main(["tune", str(exp), "--trials", "2", *QUICK, *common]) == 0
    after = trials_of("r", storage)
    assert [t.number for t in after] == list(range(len(before) + 2))
    for old in before:  # what the killed process finished is kept as it was
        if old.state == TrialState.COMPLETE:
            kept = after[old.number]
            assert (kept.state, kept.value, kept.params) == (old.state, old.value, old.params)
    new = after[len(before) :]
    assert [t.state for t in new] == [TrialState.COMPLETE] * 2
    assert len({t.user_attrs["session"] for t in new}) == 1
    assert new[0].user_attrs["session"] != before[0].user_attrs["session"]
    # a trial cut off by the kill stays RUNNING until its heartbeat's grace period runs out
    for cut in (t for t in before if t.state == TrialState.RUNNING):
        assert after[cut.number].state in (TrialState.RUNNING, TrialState.FAIL)


def test_jobs_run_trials_in_worker_processes(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH)
    storage = f"sqlite:///{tmp_path}/optuna.db"
    settings = TuneSettings(
        str(exp),
        trials=2,
        study="j",
        storage=storage,
        jobs=2,
        objective="mean_return",
        pruner="none",
        runs_dir=str(tmp_path / "runs"),
    )
    final = tune(settings)
    assert (final.complete, final.pruned, final.failed) == (2, 0, 0)
    trials = trials_of("j", storage)
    assert len(trials) == 2
    assert all(t.user_attrs["worker"].split(":")[1] != str(os.getpid()) for t in trials)


def _connects(url: str) -> str | None:
    """None if ``url`` accepts a connection, else why not."""
    try:
        with sqlalchemy.create_engine(storage_url(url)).connect():
            return None
    except sqlalchemy.exc.SQLAlchemyError as err:
        return f"cannot connect to {url}: {err}"


def _ci_postgres(command: str, state: Path) -> subprocess.CompletedProcess:
    """Run ``.ci/postgres start|stop`` with its own state file (where it notes its data
    folder), so that it neither stops nor reuses a server that CI or a developer started."""
    return subprocess.run(
        [str(CI_POSTGRES), command],
        env={**os.environ, "LAB_PG_STATE": str(state)},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="session")
def postgres_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A PostgreSQL server for the distributed test: $LAB_TEST_POSTGRES_URL if set, else a
    throwaway one that `.ci/postgres start` makes here, stopped when the session ends. Skips
    only outside CI on a machine without PostgreSQL; in CI every way of failing fails."""
    in_ci = os.environ.get("CI") == "true"
    given = os.environ.get("LAB_TEST_POSTGRES_URL")
    if given:
        if why := _connects(given):
            pytest.fail(f"LAB_TEST_POSTGRES_URL: {why}")
        yield given
        return
    if not in_ci and not glob.glob(PG_INITDB):
        pytest.skip(
            f"no PostgreSQL for the distributed test: LAB_TEST_POSTGRES_URL is not set and "
            f"there is no {PG_INITDB} to start one with (apt-get install postgresql)"
        )
    state = tmp_path_factory.mktemp("postgres") / "state"
    started = _ci_postgres("start", state)
    try:
        if started.returncode != 0:
            pytest.fail(f".ci/postgres start failed:\n{started.stderr}")
        url = started.stdout.strip()
        if why := _connects(url):
            pytest.fail(f".ci/postgres start: {why}")
        yield url
    finally:
        stopped = _ci_postgres("stop", state)
        assert stopped.returncode == 0, f".ci/postgres stop failed:\n{stopped.stderr}"


def _overlap(a: FrozenTrial, b: FrozenTrial) -> bool:
    """Whether two finished trials were running at some moment together."""
    return a.datetime_start < b.datetime_complete and b.datetime_start < a.datetime_complete


def test_two_workers_share_one_study_on_postgresql(
    postgres_url: str, write_experiment, tmp_path: Path
) -> None:
    exp = write_experiment(SEARCH, total_steps=1000)  # trials long enough to outlast start-up
    study = f"dist-{uuid.uuid4().hex[:8]}"
    common = ["--study", study, "--storage", postgres_url, "--runs-dir", str(tmp_path / "runs")]
    logs = [tmp_path / "a.log", tmp_path / "b.log"]
    procs = [
        lab_tune(exp, "--trials", "2", "--seed", "0", *common, log=logs[0]),
        lab_tune(exp, "--trials", "3", "--seed", "100", *common, log=logs[1]),
    ]
    try:
        for proc, log in zip(procs, logs, strict=True):
            assert proc.wait(timeout=180) == 0, log.read_text()
        trials = trials_of(study, postgres_url)
        sessions: dict[str, list[FrozenTrial]] = {}
        for t in trials:
            assert t.state in FINISHED
            sessions.setdefault(t.user_attrs["session"], []).append(t)
        assert sorted(len(ts) for ts in sessions.values()) == [2, 3]  # both workers contributed
        numbers = [t.number for t in trials]
        assert sorted(numbers) == list(range(5))  # unique, and the total is the sum
        assert len({t.user_attrs["worker"] for t in trials}) == 2
        first, second = sessions.values()
        spans = [(t.number, str(t.datetime_start), str(t.datetime_complete)) for t in trials]
        assert any(_overlap(a, b) for a in first for b in second), f"one after the other: {spans}"
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        if trials_of(study, postgres_url):
            optuna.delete_study(study_name=study, storage=storage_url(postgres_url))


@pytest.mark.parametrize("jobs", [1, 2])
def test_sigterm_fails_the_running_trials_and_exits(write_experiment, tmp_path, jobs) -> None:
    """`kill` of the `lab tune` process (its workers are not signalled) is a user stop: every
    running trial is marked failed instead of staying RUNNING, its training run is marked
    "interrupted", and the command exits 128 + 15 with no worker left behind."""
    exp = write_experiment(SEARCH, total_steps=100_000)  # trials far longer than the test
    storage = f"sqlite:///{tmp_path}/optuna.db"
    runs = tmp_path / "runs"
    log = tmp_path / "tune.log"
    proc = lab_tune(exp, "--trials", "4", "--jobs", str(jobs), "--study", "s",
                    "--storage", storage, "--runs-dir", str(runs), log=log,
                    busy_parent=True)  # fmt: skip
    store = make_storage(storage)
    deadline = time.time() + 120
    while len(list(runs.glob("*/train.csv"))) < jobs:  # every worker is inside training
        assert proc.poll() is None, f"lab tune exited early:\n{log.read_text()}"
        assert time.time() < deadline, f"trials did not start in 120 s:\n{log.read_text()}"
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    # the command's own bound (runner.stop_workers), and some slack
    exit_bound = (runner.WORKER_JOIN_S + runner.WORKER_KILL_S) * jobs + 30
    assert proc.wait(timeout=exit_bound) == 128 + signal.SIGTERM, log.read_text()
    trials = trials_of("s", store)
    assert len(trials) == jobs
    assert [t.state for t in trials] == [TrialState.FAIL] * jobs, log.read_text()
    statuses = [json.loads(p.read_text())["status"] for p in runs.glob("*/status.json")]
    assert statuses == ["interrupted"] * jobs
    for t in trials:  # "host:pid" of the process that ran it
        pid = int(t.user_attrs["worker"].split(":")[1])
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def _ignore_sigterm_and_sleep(ready: mp.synchronize.Event) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    ready.set()
    time.sleep(600)


def test_a_worker_that_ignores_sigterm_is_killed() -> None:
    """The command's wait for its workers is bounded even for one that never exits on SIGTERM:
    it is terminated after join_s, killed after kill_s more."""
    ctx = mp.get_context("fork")
    ready = ctx.Event()
    stubborn = ctx.Process(target=_ignore_sigterm_and_sleep, args=(ready,))
    stubborn.start()
    assert ready.wait(timeout=30)
    start = time.monotonic()
    runner.stop_workers([stubborn], join_s=0.5, kill_s=0.5)
    assert not stubborn.is_alive()
    assert stubborn.exitcode == -signal.SIGKILL
    assert time.monotonic() - start < 10
