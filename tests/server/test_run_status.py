"""Run statuses are one enum (lab.server.run_status); status.json keeps plain strings."""

from __future__ import annotations

import json

from lab.server import (
    LIVE_STATUSES,
    RESUMABLE_STATUSES,
    TERMINAL_STATUSES,
    ExperimentConfig,
    RunStatus,
    create_run,
)


def test_status_json_holds_the_plain_value(tmp_path, tiny_dict) -> None:
    run = create_run(ExperimentConfig.from_dict(tiny_dict), runs_dir=tmp_path)
    assert json.loads((run.path / "status.json").read_text())["status"] == "created"
    assert run.status()["status"] == RunStatus.CREATED
    run.write_status(status=RunStatus.RUNNING)
    assert json.loads((run.path / "status.json").read_text())["status"] == "running"
    assert run.status()["status"] == RunStatus.RUNNING  # this process is alive
    (run.path / "status.json").write_text(json.dumps({"status": "running", "pid": 0}))
    assert run.status()["status"] == RunStatus.INTERRUPTED  # its process is gone


def test_the_groups_partition_what_they_should() -> None:
    assert not LIVE_STATUSES & TERMINAL_STATUSES
    assert not LIVE_STATUSES & set(RESUMABLE_STATUSES)
    assert set(RunStatus) - LIVE_STATUSES - TERMINAL_STATUSES == {
        RunStatus.CREATED,
        RunStatus.INTERRUPTED,
    }
    assert f"{RunStatus.DIVERGED}" == "diverged" and RunStatus("paused") is RunStatus.PAUSED
