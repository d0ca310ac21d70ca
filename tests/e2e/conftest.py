"""Fixtures for the browser tests: one Chromium and one lab per test module."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from lab.sim import World
from lab.ui.app import LabApp
from tests.e2e.browser import launch, open_lab
from tests.ui.helpers import Seeker, make_server


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LabApp]:
    """The lab on cluttered with a scripted goal-seeker at the wheel, paused: SwiftShader
    re-renders every frame of a playing robot, which would starve the page on this machine."""
    root = tmp_path_factory.mktemp("lab")
    server = make_server()
    app = LabApp(
        server,
        World.preset("cluttered"),
        runs_dir=root / "runs",
        shipped_policy=root / "missing.pt",
    )
    app.player.set_policy(Seeker(), "seeker")
    app.start(play=False)
    yield app
    app.close()
    server.stop()


@pytest.fixture(scope="module")
def tab(browser: Browser, lab: LabApp) -> tuple[Page, object]:
    return open_lab(browser, lab.server)
