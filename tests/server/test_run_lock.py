"""One writer per run (lab.server.run_lock): a second `lab train --resume`, a UI worker or a
trial on a run another process trains fails at once naming that process; a lock left by a
process killed with -9 never blocks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lab.cli import main
from lab.server import JobManager, Run, create_run, train_run
from lab.server.run_lock import RunLocked, hold_run_lock

HOLD = (
    "import sys, time; from lab.server.run_lock import hold_run_lock\n"
    "with hold_run_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(600)"
)


def _holder(run: Run) -> subprocess.Popen:
    """A process that holds ``run``'s lock until killed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run.path)], stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_second_resume_fails_at_once_naming_the_holder(tiny_config, tmp_path, capsys) -> None:
    cfg = tiny_config.with_overrides({"train.total_steps": 200_000, "train.eval_every": 100_000})
    run = create_run(cfg, name="long", runs_dir=tmp_path)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "lab.cli", "train", "--resume", str(run.path)]
    first = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while run.status().get("status") != "running":
            assert first.poll() is None and time.time() < deadline, "first writer never ran"
            time.sleep(0.2)
        rows_before = (
            (run.path / "episodes.csv").read_bytes()
            if (run.path / "episodes.csv").exists()
            else b""
        )
        t0 = time.monotonic()
        assert main(["train", "--resume", str(run.path)]) == 2
        assert time.monotonic() - t0 < 10
        err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
        held = f"run long is being trained by process {first.pid} (one writer per run)"
        assert err == f"lab train: error: {held}"
        assert run.status()["pid"] == first.pid  # the second writer wrote nothing
        assert (run.path / "episodes.csv").read_bytes().startswith(rows_before)
        with pytest.raises(RunLocked, match=str(first.pid)):  # the UI's JobManager, too
            JobManager(tmp_path).resume_run(run)
    finally:
        first.kill()
        first.wait()


def test_a_lock_left_by_a_killed_process_does_not_block(tiny_config, tmp_path) -> None:
    run = create_run(tiny_config.with_overrides({"train.total_steps": 200}), runs_dir=tmp_path)
    holder = _holder(run)
    with pytest.raises(RunLocked, match=f"process {holder.pid}"):
        train_run(run)
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert (run.path / ".lock").is_file()  # left behind, and harmless
    assert train_run(run).status == "finished"


def test_lock_is_released_when_training_raises(tiny_config, tmp_path) -> None:
    run = create_run(tiny_config, runs_dir=tmp_path)
    with pytest.raises(ValueError, match="already has progress"):
        (run.path / "checkpoints" / "step_1.pt").parent.mkdir(exist_ok=True)
        (run.path / "checkpoints" / "step_1.pt").write_bytes(b"x")
        train_run(run)
    with hold_run_lock(run.path):  # free again
        pass
    assert Path(run.path / ".lock").read_text().strip() == str(os.getpid())
