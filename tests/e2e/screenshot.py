"""Make docs/lab.png: the lab in headless Chromium with the shipped policy driving in cluttered.

    .venv/bin/python -m tests.e2e.screenshot docs/lab.png

Not a test: it regenerates the README's picture (a real screenshot, not a mock-up).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from lab.server import shipped_policy
from lab.sim import World
from lab.ui.app import LabApp
from tests.e2e.browser import launch, tab_ready, wait_until
from tests.ui.helpers import make_server

HIDE_NOTIFICATIONS = "[class*='Notification'] { display: none !important; }"


def main(out: Path, seconds: float = 12.0) -> None:
    """Play the shipped policy for ``seconds`` of a tab's life, then save the tab as ``out``
    once the robot is well into an episode (so its trail shows)."""
    shipped_policy("default")  # its file must be there: FileNotFoundError saying how to get it
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=Path(tempfile.mkdtemp()) / "runs")
    app.start()
    try:
        with sync_playwright() as p:
            browser = launch(p)
            context = browser.new_context(viewport={"width": 1400, "height": 860})
            page = context.new_page()
            known = set(server.get_clients())
            page.goto(f"http://127.0.0.1:{server.get_port()}", wait_until="commit")
            tab_ready(server, page, known)
            page.add_style_tag(content=HIDE_NOTIFICATIONS)
            time.sleep(seconds)
            wait_until(lambda: app.player.step >= 60, 120, "an episode under way (a trail)")
            page.screenshot(path=str(out), timeout=120_000)
            browser.close()
    finally:
        app.close()
        server.stop()


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/lab.png"))
