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


def _assert_latest_metrics(job) -> None:
    """The final progress carries the run's latest metrics, as its files have them."""
    p = job.progress
    ep, ev = job.run.episodes(), job.run.evals()
    assert (p.status, p.step) == ("finished", job.run.config.train.total_steps)
    assert p.episodes == len(ep) > 0
    assert p.mean_return == pytest.approx(ep["return"].tail(20).mean())
    assert p.success_rate == pytest.approx((ep["outcome"].tail(100) == "goal").mean())
    last = ev.iloc[-1]
    assert p.last_eval == job.result["last_eval"]
    assert p.last_eval["step"] == last["step"] == p.step
    for key in ("success_rate", "collision_rate", "mean_return", "spl"):
        assert p.last_eval[key] == pytest.approx(last[key]), key


@pytest.mark.slow
def test_seed_groups_existing_runs_and_resuming_a_stopped_run(tmp_path, tiny_config):
    from lab.server import create_run

    cfg = tiny_config.with_overrides({"train.total_steps": 400, "train.eval_every": 200})
    with JobManager(tmp_path) as jm:
        group = jm.start_group(cfg, seeds=2, name="g")
        # An existing run folder, paused before its first step, then stopped: it checkpoints
        # at its second step.
        held = jm.start_run(create_run(cfg, name="held", runs_dir=tmp_path).path)
        jm.pause("held")
        assert [j.id for j in group] == ["g-s0", "g-s1"]
        assert [j.run.seed for j in group] == [0, 1] and {j.run.group for j in group} == {"g"}

        _until(lambda: held.progress.status == "paused", jm, what="held to pause")
        with pytest.raises(ValueError, match="already being trained by a live worker"):
            jm.resume_run(held.run)
        jm.stop("held", wait=True, timeout=60)
        assert held.status == "stopped" and 0 < held.result["step"] < 400
        stopped_at = held.result["step"]
        assert held.run.checkpoints()[-1][0] == stopped_at

        resumed = jm.resume_run(held.run.path)
        for job in (*group, resumed):
            jm.wait(job.id, timeout=120)
            assert job.status == "finished", (job.id, job.error)
            assert job.result["step"] == 400
            _assert_latest_metrics(job)
        assert resumed.run.evals()["step"].tolist() == [200, 400]
        assert [s for s, _ in resumed.run.checkpoints()] == [stopped_at, 200, 400]
        # The two seeds are different runs, not one run twice.
        assert not group[0].run.episodes().equals(group[1].run.episodes())


def test_a_batched_group_is_one_worker_whose_seeds_stop_alone(
    tmp_path, tiny_config, tiny_dict, monkeypatch
):
    """start_batched_group: a job per seed, one process; stopping one seed checkpoints and
    stops it while the others finish; an algorithm without a batched group (as one registered
    in ALGORITHMS could be: every shipped one has one) is refused naming the algorithm."""
    cfg = tiny_config.with_overrides({"train.total_steps": 2000, "train.eval_every": 1000})
    with JobManager(tmp_path) as jm:
        jobs = jm.start_batched_group(cfg, seeds=3, name="b")
        assert [j.id for j in jobs] == ["b-s0", "b-s1", "b-s2"]
        assert len({id(j.process) for j in jobs}) == 1
        _until(lambda: jm.progress("b-s1").step > 0, jm, what="the group to train")
        jm.stop("b-s1")
        for job in jobs:
            jm.wait(job.id, timeout=180)
        assert [j.status for j in jobs] == ["finished", "stopped", "finished"]
        assert 0 < jobs[1].result["step"] < 2000 == jobs[0].result["step"] == jobs[2].result["step"]
        assert jobs[1].run.checkpoints()[-1][0] == jobs[1].result["step"]
        assert all(j.run.config.train.batched_seeds for j in jobs)
        from lab.server import ExperimentConfig

        ppo = ExperimentConfig.from_dict({**tiny_dict, "algo": {"name": "ppo", "n_steps": 64}})
        monkeypatch.setattr("lab.server.jobs.BATCHED_ALGORITHMS", ("ddpg", "sac", "td3"))
        with pytest.raises(ValueError, match="algo: batched seeds train ddpg, sac, td3, not 'ppo'"):
            jm.start_batched_group(ppo, seeds=2)
