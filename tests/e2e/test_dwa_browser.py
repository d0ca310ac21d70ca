"""DWA in real headless Chromium: picked from the page's "Shipped" dropdown, it drives.

The shipped classical planner is chosen the way a user chooses it — the Play tab's Shipped
select, its "DWA" option — and then moves the robot towards the goal like any checkpoint.
"""

from __future__ import annotations

import math

import pytest

from lab.sim.dwa import DWAPlanner
from lab.ui.app import LabApp
from tests.e2e.browser import CHROMIUM, wait_until

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]


def test_dwa_chosen_in_the_page_drives_the_robot(lab: LabApp, tab) -> None:
    page, _ = tab
    page.get_by_role("tab", name="Play").click()
    page.get_by_label("Shipped").first.click()
    page.get_by_role("option", name="DWA", exact=True).click()
    wait_until(lambda: isinstance(lab.player.policy, DWAPlanner), 30, "DWA to drive")
    assert "dwa.toml (a planner tuned on" in lab.policy.driving_md.content
    lab.player.reset_episode()
    x0, y0, _ = lab.player.env.unwrapped.pose
    d0 = math.dist((x0, y0), lab.player.env.unwrapped.goal)
    for _ in range(20):
        lab.player.step_once()
    x1, y1, _ = lab.player.env.unwrapped.pose
    assert math.dist((x0, y0), (x1, y1)) > 0.1  # 20 steps of 0.1 s: it moved
    assert math.dist((x1, y1), lab.player.env.unwrapped.goal) < d0 or lab.player.step < 20
