"""Run control from the Train folder, with real workers: pause / resume / stop, continuing a
stopped or interrupted run, the progress line, and a crashed worker's notification."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from lab.server import Job, Run
from lab.sim import World
from lab.ui.app import LabApp
from tests.ui.helpers import make_server, wait_for


def start_td3(app: LabApp, total_steps: int) -> Job:
    """Start a TD3 run on one env from the form; returns its job."""
    t = app.training
    t.algo.value = "td3"
    t.total_steps.value = total_steps
    t.num_envs.value = 1
    t.start_button.value = True
    (job,) = app.jobs.jobs()
    return job


def control(app: LabApp, action: str) -> None:
    """Click Pause, Resume or Stop."""
    app.training.control.value = action


def progress_line(app: LabApp) -> str:
    app.training.poll()
    return app.training.status_md.content


def test_pause_resume_stop_and_resume_a_stopped_run(app: LabApp) -> None:
    job = start_td3(app, 100_000)  # far more than this test lets it train
    line = re.compile(
        rf"\*\*{job.id}\*\*: running · step ([\d,]+) / 100,000 · [\d,]+ steps/s · ETA \d+:\d\d"
    )
    wait_for(lambda: line.search(progress_line(app)), 90, "steps, steps/s and an ETA")
    step = job.progress.step
    assert app.training.progress.value == pytest.approx(100 * step / 100_000, abs=1.0)

    control(app, "Pause")
    assert job.status == "paused"
    wait_for(lambda: app.jobs.progress(job.id).status == "paused", 30, "the worker to pause")
    held = app.jobs.progress(job.id).step
    paused = progress_line(app)
    assert ": paused · step" in paused
    assert "steps/s" not in paused and "ETA" not in paused  # no decaying rate, no hours ETA
    control(app, "Resume")
    wait_for(lambda: app.jobs.progress(job.id).step > held, 30, "training to go on")
    assert job.status == "running" and ": running · step" in progress_line(app)

    control(app, "Stop")
    app.jobs.wait(job.id, timeout=60)
    assert job.status == "stopped" and not job.alive
    stopped_at = job.run.status()["step"]
    control(app, "Resume")  # no live worker: a new one continues the run
    again = app.jobs.get(job.id)
    assert again is not job and again.alive
    wait_for(lambda: app.jobs.progress(job.id).step > stopped_at, 90, "the resumed run")
    assert again.status == "running"
    control(app, "Stop")
    app.jobs.wait(job.id, timeout=60)
    assert again.status == "stopped"


def test_a_run_that_finishes_leaves_no_zombie_worker(app: LabApp) -> None:
    job = start_td3(app, 2500)  # just past the recipe's 2000-step warm-up: a run that can train
    wait_for(lambda: ": finished · step" in progress_line(app), 120, "the run to finish")
    pid = job.process.pid

    def reaped() -> bool:  # exited and waited for: no /proc entry (a zombie keeps one)
        progress_line(app)  # the panel's poll, as the app's poller runs it
        return not Path(f"/proc/{pid}").exists()

    wait_for(reaped, 30, "the finished worker to be reaped")


@pytest.fixture
def interrupted(tiny_run: Run, tmp_path: Path) -> Iterator[tuple[LabApp, Run]]:
    """A lab opened on a runs folder where an earlier session's run was cut off at step 400
    of 600 (its process killed: status.json still says "running", with a pid long gone)."""
    run = Run(shutil.copytree(tiny_run.path, tmp_path / "runs" / "cut"))
    (run.checkpoint_dir / "step_600.pt").unlink()
    gone = subprocess.Popen(["true"])
    gone.wait()
    status = json.loads((run.path / "status.json").read_text())
    status.update(status="running", step=400, checkpoint_step=400, pid=gone.pid)
    (run.path / "status.json").write_text(json.dumps(status))
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=run.path.parent)
    yield app, run
    app.close()
    server.stop()


def test_resume_continues_an_interrupted_run_from_an_earlier_session(
    interrupted: tuple[LabApp, Run], notes: list[tuple[str, str]]
) -> None:
    app, run = interrupted
    assert run.status()["status"] == "interrupted"
    app.training.runs.value = run.id
    assert "not training in this session" in app.training.status_md.content
    control(app, "Pause")
    assert notes[-1] == ("Run control", "Pause: select a run that is training now")
    assert not app.jobs.jobs()

    control(app, "Resume")
    (job,) = app.jobs.jobs()
    assert job.id == run.id and notes[-1] == ("Training resumed", f"run {run.id}")
    app.jobs.wait(job.id, timeout=120)
    assert job.status == "finished" and job.result["step"] == 600
    assert run.status()["status"] == "finished"
    assert [s for s, _ in run.checkpoints()][-1] == 600

    control(app, "Resume")  # a finished run has nothing left to train
    assert "run cut is finished" in notes[-1][1] and len(app.jobs.jobs()) == 1


def test_a_crashed_worker_is_reported_once_with_its_reason(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    job = start_td3(app, 100_000)
    os.kill(job.process.pid, signal.SIGKILL)
    wait_for(lambda: app.jobs.get(job.id).status == "failed", 30, "the job to fail")
    app.training.poll()
    crashed = [n for n in notes if n[0] == f"Run {job.id} failed"]
    assert crashed == [
        (f"Run {job.id} failed", "worker process exited with code -9 without a result")
    ]
    app.poll()  # the panels go on; the notification is not repeated
    assert len([n for n in notes if n[0] == f"Run {job.id} failed"]) == 1
    assert f"**{job.id}**: failed" in app.training.status_md.content
    app.player.step_once()  # and the rest of the lab with them


def test_seeds_train_together_and_the_plots_show_each_seed_and_their_band(app: LabApp) -> None:
    """Seeds = 3 with TD3: one worker trains the three runs as one batched learner (one job per
    run, one process), each finishes in its own folder, and the plots overlay every seed and
    the group's mean with its band."""
    t = app.training
    t.algo.value = "td3"
    t.total_steps.value = 2200  # past the recipe's 2000-step warm-up
    t.num_envs.value = 1
    t.seeds.value = 3
    t.start_button.value = True
    jobs = app.jobs.jobs()
    assert len(jobs) == 3 and len({j.process.pid for j in jobs}) == 1
    group = jobs[0].run.group
    assert [j.id for j in jobs] == [f"{group}-s{k}" for k in range(3)]
    assert app.curves.compared == [j.id for j in jobs] + [f"group:{group}"]
    wait_for(lambda: all(app.jobs.progress(j.id).status == "finished" for j in jobs), 180,
             "the three seeds to finish")  # fmt: skip
    for j in jobs:
        assert j.run.config.train.batched_seeds and j.run.status()["step"] == 2200


def test_a_seed_count_out_of_range_is_refused(app: LabApp) -> None:
    app.training.seeds.value = 9
    with pytest.raises(ValueError, match="Seeds: must be a whole number from 1 to 8, got 9"):
        app.training.seed_count()
    app.training.start_button.value = True  # the click is refused: nothing starts
    assert app.jobs.jobs() == []
