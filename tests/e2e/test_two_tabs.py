"""Two browser tabs on one lab (two browser contexts): they share the world and the playback.

In its own module, with a fresh lab: a second viser client replaying a long session's state
on this GPU-less machine is too slow to test against.
"""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Browser

from lab.ui.app import LabApp
from tests.e2e.browser import CHROMIUM, open_lab, wait_until

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]


def test_two_tabs_share_one_lab(browser: Browser, lab: LabApp, tab) -> None:
    page, _ = tab
    other, _ = open_lab(browser, lab.server)
    slow = 90_000  # a freshly loaded viser client is sluggish for a while on this machine
    target = lab.player.step + 1
    page.get_by_role("button", name="Step", exact=True).click(timeout=slow)  # on the Play tab
    other.get_by_text(re.compile(rf"episode step {target}\b")).wait_for(timeout=slow)
    page.get_by_role("tab", name="Edit").click(timeout=slow)
    other.get_by_role("tab", name="Edit").click(timeout=slow)
    checkbox = other.get_by_role("checkbox", name="Random start/goal")
    assert checkbox.is_checked(timeout=slow)  # cluttered samples start and goal
    page.get_by_role("checkbox", name="Random start/goal").click(timeout=slow)
    wait_until(lambda: not checkbox.is_checked(), 30, "the other tab's checkbox")
    # viser shows the new value in every tab before the server's callback has run: wait for it
    wait_until(lambda: lab.doc.data["goal"] is not None, 30, "the one shared world to change")
    other.context.close()
