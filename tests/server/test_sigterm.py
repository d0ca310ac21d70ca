"""SIGTERM in the middle of `lab train` is a user stop, like Ctrl-C: status.json says
"interrupted", the metric files end on whole rows, the exit code is non-zero, and
`lab train --resume` finishes the run with no duplicated and no missing metric rows."""

from __future__ import annotations

import json
import signal
import time

import pytest

from lab.cli import main
from lab.server import Run, train_config
from tests.server.test_resume import _lab


@pytest.mark.slow
def test_sigterm_marks_the_run_interrupted_and_resume_completes_it(
    tmp_path, tiny_config, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    cfg = tiny_config.with_overrides({"train.total_steps": 1000})
    (tmp_path / "exp.toml").write_text(cfg.to_toml())
    proc = _lab("train", "exp.toml", "--name", "t", "--runs-dir", "runs", cwd=tmp_path)
    path = tmp_path / "runs" / "t-s0"
    deadline = time.monotonic() + 120
    while not (path / "checkpoints" / "step_200.pt").exists():
        assert proc.poll() is None, proc.stdout.read().decode()[-2000:]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 128 + signal.SIGTERM, out[-2000:]
    # The file itself, not Run.status() (which calls any dead "running" run interrupted).
    status = json.loads((path / "status.json").read_text())
    assert status["status"] == "interrupted", status
    for table in ("episodes", "evals", "train"):
        text = (path / f"{table}.csv").read_text()
        assert text.endswith("\n"), f"{table}.csv ends in a partial row"
    run = Run(path)
    stopped_at = run.checkpoints()[-1][0]
    assert 200 <= stopped_at < 1000

    assert main(["train", "--resume", "t-s0", "--runs-dir", "runs"]) == 0
    assert "t-s0: finished at step 1000" in capsys.readouterr().out
    assert run.status()["status"] == "finished"
    ref = train_config(cfg, runs_dir=tmp_path / "ref", name="t").run
    assert run.evals()["step"].tolist() == ref.evals()["step"].tolist()
    assert run.train_log()["step"].tolist() == ref.train_log()["step"].tolist()
    assert [s for s, _ in run.checkpoints()] == [s for s, _ in ref.checkpoints()]
    ep = run.episodes()
    assert ep["step"].is_monotonic_increasing and not ep.duplicated(["step", "env"]).any()
    assert ep["step"].max() <= 1000 and (ep["step"] > stopped_at).any()
