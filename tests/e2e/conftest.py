"""Fixtures for the browser tests: one Chromium and one lab per test module."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from lab.server.stress import Acts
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


@contextmanager
def paused_lab(
    root: Path,
    shipped: Path | None = None,
    driver: Acts | None = None,
    random_start_goal: bool = True,
) -> Iterator[LabApp]:
    """The lab on cluttered (runs under ``root``), started paused: SwiftShader re-renders every
    frame of a playing robot, which would starve the page on this machine. ``shipped`` drives
    (the shipped policy file; None: none), or the scripted ``driver`` when given; with
    ``random_start_goal=False`` the thesis start and goal. Closed, its server stopped, after."""
    server = make_server()
    app = LabApp(
        server,
        World.preset("cluttered"),
        runs_dir=root / "runs",
        shipped_policy=shipped or root / "missing.pt",
    )
    try:
        if driver is not None:
            app.player.set_policy(driver, type(driver).__name__.lower())
        if not random_start_goal:
            app.doc.set_random_start_goal(False)
        app.start(play=False)
        yield app
    finally:
        app.close()
        server.stop()


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LabApp]:
    """The lab on cluttered with a scripted goal-seeker at the wheel, paused."""
    with paused_lab(tmp_path_factory.mktemp("lab"), driver=Seeker()) as app:
        yield app


@pytest.fixture(scope="module")
def tab(browser: Browser, lab: LabApp) -> tuple[Page, object]:
    return open_lab(browser, lab.server)
