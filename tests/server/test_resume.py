"""kill -9 in the middle of `lab train`, then `lab train --resume`: the metrics have the same
shape as an uninterrupted run — no duplicated and no missing steps."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from lab.cli import main
from lab.server import Run, train_config


def _lab(*args: str, cwd) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "lab.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip


@pytest.mark.slow
def test_kill_9_then_resume_matches_an_uninterrupted_run(
    tmp_path, tiny_config, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    cfg = tiny_config.with_overrides({"train.total_steps": 1000, "train.eval_every": 400})
    (tmp_path / "exp.toml").write_text(cfg.to_toml())
    proc = _lab("train", "exp.toml", "--name", "k", "--runs-dir", "runs", cwd=tmp_path)
    ckpts = tmp_path / "runs" / "k-s0" / "checkpoints"
    deadline = time.monotonic() + 120
    while not (ckpts / "step_400.pt").exists():
        assert proc.poll() is None, proc.stdout.read().decode()[-2000:]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    run = Run(tmp_path / "runs" / "k-s0")
    killed_at = run.checkpoints()[-1][0]
    assert 400 <= killed_at < 1000
    assert run.status()["status"] == "interrupted"

    assert main(["train", "--resume", "k-s0", "--runs-dir", "runs"]) == 0  # `lab train --resume`
    assert "k-s0: finished at step 1000" in capsys.readouterr().out

    ref = train_config(cfg, runs_dir=tmp_path / "ref", name="k").run
    assert run.status()["status"] == "finished"
    for table in ("evals", "train"):
        got = run.evals() if table == "evals" else run.train_log()
        want = ref.evals() if table == "evals" else ref.train_log()
        assert got.columns.tolist() == want.columns.tolist()
        assert got["step"].tolist() == want["step"].tolist(), table
    assert [s for s, _ in run.checkpoints()] == [s for s, _ in ref.checkpoints()]
    ep, ep_ref = run.episodes(), ref.episodes()
    assert ep.columns.tolist() == ep_ref.columns.tolist()
    assert ep["step"].is_monotonic_increasing and not ep.duplicated(["step", "env"]).any()
    assert ep["step"].max() <= 1000 and (ep["step"] > killed_at).any()
    # Before the kill the interrupted run is the same computation as the reference.
    pre = ep[ep["step"] <= killed_at].reset_index(drop=True)
    pd.testing.assert_frame_equal(pre, ep_ref[ep_ref["step"] <= killed_at].reset_index(drop=True))
    ev = run.evals()
    pd.testing.assert_frame_equal(
        ev[ev["step"] <= killed_at], ref.evals()[ref.evals()["step"] <= killed_at]
    )
