"""kill -9 in the middle of `lab train`, then `lab train --resume`: the metrics have the same
shape as an uninterrupted run — no duplicated and no missing steps — and the same rows as a run
stopped cleanly at that checkpoint and resumed.

The kill must come when the metric files already hold rows past the last checkpoint, or the
resume would have nothing to drop. The experiment makes that certain: its evaluation world puts
the goal out of reach within an episode, so under the sparse reward every evaluation is a
timeout with return 0 and only the first (step 200) is a new best and writes a checkpoint;
periodic checkpoints are off. Every later evaluation row is then past the last checkpoint at
once, and episode and train rows are once the recorder's timed flush has run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import torch

from lab.cli import main
from lab.server import (
    ExperimentConfig,
    Run,
    TrainHooks,
    create_run,
    load_checkpoint,
    train_config,
    train_run,
)

# No policy gets 4 m in 60 steps of at most 0.022 m, nor hits a wall 5 m away.
FAR_GOAL = {"version": 1, "name": "far", "arena": {"width": 10.0, "height": 10.0},
            "obstacles": [], "start": {"x": 0.0, "y": 0.0, "yaw": 0.0},
            "goal": {"x": 4.0, "y": 0.0}}  # fmt: skip
FIRST_CKPT = 200  # the first evaluation: the only new best, the only checkpoint before the end


def _lab(*args: str, cwd) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "lab.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip


def far_goal_config(tiny: ExperimentConfig, total_steps: int) -> ExperimentConfig:
    """The tiny experiment with the unreachable evaluation goal (see the module docstring)."""
    return tiny.with_overrides(
        {
            "reward.preset": "sparse",
            "train.total_steps": total_steps,
            "train.eval_every": FIRST_CKPT,
            "train.checkpoint_every": 10 * total_steps,  # only best and final checkpoints
            "train.eval_worlds": [FAR_GOAL],
        }
    )


def rows_past_checkpoint(path: Path) -> dict[str, int]:
    """Rows on disk now, per metric table, with a step past the run's latest checkpoint
    ({} before the run folder or its first checkpoint exists)."""
    if not (path / "config.toml").is_file():
        return {}
    run = Run(path)
    ckpts = run.checkpoints()
    if not ckpts:
        return {}
    step = ckpts[-1][0]
    tables = {"episodes": run.episodes(), "evals": run.evals(), "train": run.train_log()}
    return {name: int((table["step"] > step).sum()) for name, table in tables.items()}


def wait_for(proc: subprocess.Popen, cond, what: str, timeout: float = 120.0) -> None:
    """Poll `cond` while `proc` runs; fail with its output if it exits first."""
    deadline = time.monotonic() + timeout
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"lab train exited before {what}:\n{proc.stdout.read().decode()[-2000:]}")
        assert time.monotonic() < deadline, f"no {what} within {timeout} s"
        time.sleep(0.02)


def stopped_and_resumed(cfg: ExperimentConfig, runs_dir: Path, name: str) -> Run:
    """The reference: the same experiment stopped cleanly at its first checkpoint and resumed
    in this process (what a resume from that checkpoint must reproduce exactly)."""
    first = train_config(
        cfg, runs_dir=runs_dir, name=name, hooks=TrainHooks(on_eval=lambda *_: False)
    )
    assert first.step == FIRST_CKPT and first.run.episodes()["step"].max() <= FIRST_CKPT
    train_run(first.run, resume=True)
    return first.run


def assert_resumed_like_reference(run: Run, ref: Run, cfg: ExperimentConfig) -> None:
    """Uninterrupted shape (every scheduled row once), the reference's rows, a consistent best."""
    total, tc = cfg.train.total_steps, cfg.train
    assert run.status()["status"] == "finished"
    assert ref.evals()["step"].tolist() == list(range(tc.eval_every, total + 1, tc.eval_every))
    assert ref.train_log()["step"].tolist() == list(range(tc.log_every, total + 1, tc.log_every))
    ep = run.episodes()
    assert ep["step"].is_monotonic_increasing and not ep.duplicated(["step", "env"]).any()
    pd.testing.assert_frame_equal(ep, ref.episodes())
    pd.testing.assert_frame_equal(run.evals(), ref.evals())
    timing = ["time_s", "steps_per_s"]
    pd.testing.assert_frame_equal(
        run.train_log().drop(columns=timing), ref.train_log().drop(columns=timing)
    )
    assert [s for s, _ in run.checkpoints()] == [FIRST_CKPT, total]
    # best.pt: the first evaluation (all later ones tie with it), restored as a copy of its step.
    best = run.best_checkpoint()
    assert best.read_bytes() == (run.checkpoint_dir / f"step_{FIRST_CKPT}.pt").read_bytes()
    assert load_checkpoint(best)["best"] == load_checkpoint(ref.best_checkpoint())["best"]
    assert run.best_eval()["step"] == load_checkpoint(best)["step"] == FIRST_CKPT


@pytest.mark.slow
def test_kill_9_then_resume_matches_an_uninterrupted_run(
    tmp_path, tiny_config, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    # Long enough that the flush FLUSH_EVERY_S after step 200 comes well before the end.
    cfg = far_goal_config(tiny_config, total_steps=8000)
    (tmp_path / "exp.toml").write_text(cfg.to_toml())
    proc = _lab("train", "exp.toml", "--name", "k", "--runs-dir", "runs", cwd=tmp_path)
    path = tmp_path / "runs" / "k-s0"

    def every_table_past_the_checkpoint() -> bool:
        past = rows_past_checkpoint(path)
        return bool(past) and all(past.values())

    wait_for(proc, every_table_past_the_checkpoint, "rows past the checkpoint")
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    past = rows_past_checkpoint(path)
    assert all(past.values()) and set(past) == {"episodes", "evals", "train"}, past
    run = Run(path)
    assert run.checkpoints()[-1][0] == FIRST_CKPT
    assert run.status()["status"] == "interrupted"

    assert main(["train", "--resume", "k-s0", "--runs-dir", "runs"]) == 0  # `lab train --resume`
    assert "k-s0: finished at step 8000" in capsys.readouterr().out
    assert_resumed_like_reference(run, stopped_and_resumed(cfg, tmp_path / "ref", "k"), cfg)


@pytest.mark.parametrize("save", [False, True])
def test_the_replay_buffer_is_checkpointed_only_when_configured(tmp_path, tiny_config, save):
    """train.save_replay_buffer (off by default): the checkpoint holds the agent's buffer and
    a resume restores it transition for transition; without it the resumed buffer is empty."""
    from lab.server.training import _Trainer

    overrides = {"train.total_steps": 400, "train.eval_every": 200, "train.eval_episodes": 1}
    cfg = tiny_config.with_overrides(
        {**overrides, "train.save_replay_buffer": True} if save else overrides
    )
    assert cfg.train.save_replay_buffer is save
    run = create_run(cfg, runs_dir=tmp_path)
    first = _Trainer(run, TrainHooks(on_eval=lambda step, m: False))  # stops at step 200
    first.setup(resume=False)
    assert first.train().step == 200
    live = first.agent.buffer
    assert len(live) > 0
    saved = load_checkpoint(run.latest_checkpoint())["agent"]
    assert ("buffer" in saved) is save

    second = _Trainer(run, TrainHooks())
    second.setup(resume=True)
    restored = second.agent.buffer
    if not save:
        assert len(restored) == 0
    else:
        n = len(live)
        assert (len(restored), restored.pos) == (n, live.pos)
        for key in ("obs", "next_obs", "actions", "rewards", "terminated"):
            assert torch.equal(getattr(restored, key)[:n], getattr(live, key)[:n]), key
    assert second.train().step == 400
