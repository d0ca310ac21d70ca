"""The Train tab's "Seeds" field in a real browser: Start trains the seeds together and the
page's charts draw each seed and the group's mean with its band."""

from __future__ import annotations

import pytest

from lab.ui.app import LabApp
from tests.e2e.browser import CHROMIUM, wait_until
from tests.e2e.test_lab_browser import charts

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]


def test_two_seeds_start_together_and_chart_each_seed_and_the_band(lab: LabApp, tab) -> None:
    page, _ = tab
    t = lab.training
    t.algo.value = "td3"
    t.total_steps.value = 20_000  # training all test long
    t.num_envs.value = 1
    t.seeds.value = 2
    page.get_by_role("tab", name="Train").click()
    page.get_by_role("button", name="Start", exact=True).click()
    wait_until(lambda: len(lab.jobs.jobs()) == 2, 10, "the two seeds' jobs")
    jobs = lab.jobs.jobs()
    assert jobs[0].process is jobs[1].process  # one batched learner
    # return and train charts: x, the selected run's dots and line, each seed's line, the
    # group's mean and its band's two edges; success: the same with one line per run
    wait_until(lambda: charts(page) == [7, 8, 8], 90, "every seed and the band charted")
    bands = page.evaluate(
        "Object.values(window.__viserTestpoints?.uplots ?? {})"
        ".map(t => (t.chart.bands ?? []).length)"
    )
    assert sorted(bands) == [1, 1, 1]
