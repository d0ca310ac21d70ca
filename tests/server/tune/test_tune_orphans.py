"""kill -9 of the `lab tune` parent: its worker processes stop too (exit_with_parent), failing
their trials instead of training on as orphans."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from optuna.trial import TrialState

from tests.server.tune.test_tune_processes import SEARCH, lab_tune, trials_of


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(") ")[-1].startswith("Z"))


def test_workers_exit_when_the_parent_is_killed(write_experiment, tmp_path: Path) -> None:
    exp = write_experiment(SEARCH, total_steps=200_000)  # trials far longer than the test
    storage = f"sqlite:///{tmp_path}/optuna.db"
    log = tmp_path / "tune.log"
    args = ["--trials", "4", "--jobs", "2", "--study", "o", "--storage", storage]
    proc = lab_tune(exp, *args, "--runs-dir", str(tmp_path / "runs"), log=log)
    try:
        deadline = time.time() + 120
        while len(running := [t for t in trials_of("o", storage) if t.state == TrialState.RUNNING
                              and "worker" in t.user_attrs]) < 2:  # fmt: skip
            assert proc.poll() is None, f"lab tune exited early:\n{log.read_text()}"
            assert time.time() < deadline, f"two trials never ran:\n{log.read_text()}"
            time.sleep(0.5)
        workers = [int(t.user_attrs["worker"].rsplit(":", 1)[1]) for t in running]
        assert all(_alive(pid) for pid in workers)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.time() + 60
        while any(_alive(pid) for pid in workers):
            assert time.time() < deadline, f"orphaned workers {workers} still run"
            time.sleep(0.5)
        states = {t.number: t.state for t in trials_of("o", storage)}
        assert [states[t.number] for t in running] == [TrialState.FAIL] * 2
    finally:
        if proc.poll() is None:
            proc.kill()
