"""Fixtures for the lab.ui tests: a tiny trained run and the app.

The app is built on a real viser server (on a free port) without any browser: the tests drive
its GUI handlers by assigning to the handles, which is what a browser's message ends up doing.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import lab.ui.checkpoints
import lab.ui.editor
import lab.ui.notify
import lab.ui.training_panel
from lab.server import ExperimentConfig, Run, train_config
from lab.sim import NavEnv, World
from lab.ui.app import LabApp
from tests.ui.helpers import TINY, make_server


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile the kernels playback runs before any test times it: the suite's numba cache
    starts empty (tests/conftest.py), and a cold compile takes seconds."""
    for world in ("cluttered", "moving"):
        env = NavEnv(world=world, reward="geodesic")
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))


@pytest.fixture
def notes(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    """Every notification the lab shows, as (title, body): the guarded handlers' errors and
    what the panels tell (a crashed worker, a resumed run...)."""
    seen: list[tuple[str, str]] = []
    for module in (lab.ui.notify, lab.ui.training_panel, lab.ui.checkpoints, lab.ui.editor):
        monkeypatch.setattr(module, "notify", lambda s, t, b, **k: seen.append((t, b)))
    return seen


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """A 600-step TD3 run with checkpoints at 200, 300, 400, 600 and a best.pt (~5 s)."""
    runs = tmp_path_factory.mktemp("runs")
    return train_config(ExperimentConfig.from_dict(TINY), runs_dir=runs, name="tiny").run


@contextmanager
def running_lab(
    runs_dir: Path, shipped_policy: Path | None, world: str = "cluttered"
) -> Iterator[LabApp]:
    """The lab on ``world``, not yet playing, closed (and its server stopped) after;
    ``shipped_policy`` None: the package's default one drives."""
    server = make_server()
    lab_app = LabApp(server, World.preset(world), runs_dir=runs_dir, shipped_policy=shipped_policy)
    try:
        yield lab_app
    finally:
        lab_app.close()
        server.stop()


@pytest.fixture
def app(tmp_path: Path) -> Iterator[LabApp]:
    """The lab on the cluttered world with no shipped policy, not yet playing."""
    with running_lab(tmp_path / "runs", tmp_path / "missing.pt") as lab_app:
        yield lab_app


@pytest.fixture
def shipped_app(tmp_path: Path) -> Iterator[LabApp]:
    """The lab on the empty world with the default shipped policy driving, not playing."""
    with running_lab(tmp_path / "runs", None, world="empty") as lab_app:
        yield lab_app


@pytest.fixture
def run_app(tiny_run: Run) -> Iterator[LabApp]:
    """The lab whose runs folder holds the tiny trained run."""
    with running_lab(tiny_run.path.parent, tiny_run.path / "missing.pt") as lab_app:
        yield lab_app


@pytest.fixture
def growing(tiny_run: Run, tmp_path: Path) -> Iterator[tuple[LabApp, Run]]:
    """The lab on a copy of the tiny run, which the test then "trains" further."""
    run = Run(shutil.copytree(tiny_run.path, tmp_path / "runs" / "grow"))
    with running_lab(run.path.parent, tmp_path / "x") as lab_app:
        yield lab_app, run
