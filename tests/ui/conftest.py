"""Fixtures for the lab.ui tests: a tiny trained run and the app.

The app is built on a real viser server (on a free port) without any browser: the tests drive
its GUI handlers by assigning to the handles, which is what a browser's message ends up doing.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

import lab.ui.notify
from lab.server import ExperimentConfig, Run, train_config
from lab.sim import World
from lab.ui.app import LabApp
from tests.ui.helpers import TINY, make_server


@pytest.fixture
def notes(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    """Every notification the guarded handlers raise, as (title, body)."""
    seen: list[tuple[str, str]] = []
    monkeypatch.setattr(lab.ui.notify, "notify", lambda s, t, b, **k: seen.append((t, b)))
    return seen


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """A 600-step TD3 run with checkpoints at 200, 300, 400, 600 and a best.pt (~5 s)."""
    runs = tmp_path_factory.mktemp("runs")
    return train_config(ExperimentConfig.from_dict(TINY), runs_dir=runs, name="tiny").run


@pytest.fixture
def app(tmp_path: Path) -> Iterator[LabApp]:
    """The lab on the cluttered world with no shipped policy, not yet playing."""
    server = make_server()
    lab_app = LabApp(
        server,
        World.preset("cluttered"),
        runs_dir=tmp_path / "runs",
        shipped_policy=tmp_path / "missing.pt",
    )
    yield lab_app
    lab_app.close()
    server.stop()
