"""JobManager: pause / resume / stop a live worker, several jobs at once, crashes surfaced."""

from __future__ import annotations

import os
import signal
import time

import pytest

from lab.server import JobManager


def _until(cond, jm: JobManager, timeout: float = 90.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        jm.poll()
        time.sleep(0.05)


@pytest.mark.slow
def test_control_and_failures_of_concurrent_workers(tmp_path, tiny_config):
    long = tiny_config.with_overrides({"train.total_steps": 10**6, "train.eval_episodes": 0})
    with JobManager(tmp_path) as jm:
        a = jm.start(long, name="a")
        # b crashes when it first checkpoints: its checkpoints folder is a file.
        b = jm.start(tiny_config, name="b")
        (b.run.path / "checkpoints").rmdir()
        (b.run.path / "checkpoints").write_text("not a folder")
        c = jm.start(long, name="c")
        assert {j.id for j in jm.jobs()} == {"a", "b", "c"}

        _until(lambda: jm.progress("a").step > 0 and jm.progress("c").step > 0, jm, what="steps")
        jm.pause("a")
        assert jm.progress("a").status == "paused"
        _until(lambda: a.progress.status == "paused", jm, what="worker to pause")
        paused_at = jm.progress("a").step
        time.sleep(1.0)
        assert jm.progress("a").step == paused_at
        assert a.run.status()["status"] == "paused"
        jm.resume("a")
        _until(lambda: jm.progress("a").step > paused_at, jm, what="resumed steps")
        assert jm.progress("a").status == "running"
        p = jm.progress("a")
        assert p.steps_per_s > 0 and p.eta_s is not None and p.total_steps == 10**6

        os.kill(c.process.pid, signal.SIGKILL)  # dies without a word
        jm.wait("c", timeout=30)
        assert c.status == "failed" and "exited with code -9" in c.error

        jm.wait("b", timeout=90)
        assert b.status == "failed"
        assert "Traceback" in b.error and "NotADirectoryError" in b.error
        assert "NotADirectoryError" in b.run.status()["error"]

        job = jm.stop("a", wait=True, timeout=60)
        assert job.status == "stopped" and not job.alive
        assert job.result["step"] == job.run.checkpoints()[-1][0] > paused_at
        assert job.run.status()["status"] == "stopped"


@pytest.mark.slow
def test_ctrl_c_is_left_to_the_manager_and_sigterm_stops_a_worker_cleanly(tmp_path, tiny_config):
    long = tiny_config.with_overrides({"train.total_steps": 10**6, "train.eval_episodes": 0})
    with JobManager(tmp_path) as jm:
        job = jm.start(long, name="w")
        _until(lambda: jm.progress("w").step > 0, jm, what="steps")
        os.kill(job.process.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends the group
        time.sleep(1.0)
        jm.poll()
        assert job.alive and job.status == "running"
        os.kill(job.process.pid, signal.SIGTERM)
        jm.wait("w", timeout=60)
        assert job.status == "stopped" and job.run.status()["status"] == "stopped"
        assert job.result["step"] == job.run.checkpoints()[-1][0] > 0
