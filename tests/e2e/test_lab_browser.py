"""The lab in real headless Chromium: rendering, training from the page, click latency while
training, the checkpoint slider, dragging with the gizmo.

One lab and one browser serve the whole module (starting them is most of the cost); the run that
"Start" launches keeps training in its worker while the later tests use it.
"""

from __future__ import annotations

import logging
import math
import re
import time
from io import BytesIO

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Browser, Page
from playwright.sync_api import Error as PlaywrightError

from lab.ui.app import LabApp
from lab.ui.plots import RETURN_COLOR
from tests.e2e.browser import (
    CHROMIUM,
    canvas_is_rendered,
    open_lab,
    project,
    settle,
    wait_until,
)

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]
log = logging.getLogger(__name__)


def test_the_canvas_renders_the_lab(tab) -> None:
    page, _ = tab
    png = page.locator("canvas").first.screenshot(timeout=90_000)
    assert canvas_is_rendered(png)


def test_start_in_the_page_draws_live_curves_in_every_tab(
    browser: Browser, lab: LabApp, tab
) -> None:
    """Start with nothing ticked under "Compare with": the return and success charts draw the
    live run, in the tab that started it and in one opened before Start (a chart built before
    any data once stored a NaN x range in the page and drew nothing for the whole run)."""
    page, _ = tab
    other, _ = open_lab(browser, lab.server)
    t = lab.training
    t.algo.value = "td3"
    t.total_steps.value = 20_000  # checkpoints every 2000 steps; training all module long
    t.num_envs.value = 2
    for p in (page, other):
        p.get_by_role("tab", name="Train").click()
    page.get_by_role("button", name="Start", exact=True).click()
    wait_until(lambda: lab.jobs.jobs(), 10, "the job to start")
    wait_until(lambda: lab.curves.points >= 3, 90, "episode returns in the plot")
    x = lab.curves.return_plot.data[0]  # what the page was sent
    assert len(x) > 0 and (x > 0).all() and (x <= 20_000).all()
    for p in (page, other):
        assert p.locator(".uplot").count() == 3  # return, success, train.csv metric
        wait_until(lambda p=p: charts(p) == [2, 3, 3], 30, "the charts built")
        wait_until(lambda p=p: axes_hold_the_data(p), 30, "the charts' axes to hold the data")
        wait_until(lambda p=p: drawn(p, RETURN_COLOR) > 50, 30, "the return curve drawn")
    other.context.close()
    lab.curves.compare[t.selected_run_id].value = True  # an overlay: columns with gaps
    wait_until(lambda: charts(page) == [3, 4, 4], 30, "the charts with the compared run")
    settle(page)
    assert axes_hold_the_data(page)


def charts(page: Page) -> list[int]:
    """How many series each uPlot chart in the page has, in increasing order (the charts
    viser registers for tests; a rebuilt chart, one whose y range changed, registers anew)."""
    return sorted(
        page.evaluate(
            "Object.values(window.__viserTestpoints?.uplots ?? {}).map(t => t.chart.series.length)"
        )
    )


def axes_hold_the_data(page: Page) -> bool:
    """Whether every chart has finite x and y ranges that hold all its finite points (the
    page never rescales a chart when data arrives: an autoscaled axis keeps the range of its
    first data, none at all — NaN — when it had none)."""
    charts = page.evaluate(
        "Object.values(window.__viserTestpoints?.uplots ?? {}).map(t => {"
        "  const s = t.chart.scales, d = t.chart.data;"
        "  const xs = Array.from(d[0] ?? []), ys = [];"
        "  d.slice(1).forEach(c => Array.from(c).forEach((v, i) => {"
        "    if (Number.isFinite(v)) ys.push([xs[i], v]); }));"
        "  return [s.x.min, s.x.max, s.y.min, s.y.max, ys]; })"
    )

    def finite(*values: object) -> bool:
        return all(isinstance(v, int | float) and math.isfinite(v) for v in values)

    return bool(charts) and all(
        finite(x0, x1, y0, y1) and all(x0 <= x <= x1 and y0 <= y <= y1 for x, y in points)
        for x0, x1, y0, y1, points in charts
    )


def drawn(page: Page, color: tuple[int, int, int], chart: int = 0) -> int:
    """How many pixels of chart ``chart``'s plot canvas (0: the return plot) are drawn in
    ``color`` (within a small tolerance): what the user sees, not what the page was sent.
    0 when the chart was rebuilt (a new y range) while it was being taken: ask again."""
    canvas = page.locator(".uplot canvas").nth(chart)
    try:
        canvas.scroll_into_view_if_needed(timeout=10_000)
        png = canvas.screenshot(timeout=30_000)
    except PlaywrightError:
        return 0
    pixels = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16).reshape(-1, 3)
    return int((np.abs(pixels - np.asarray(color)).max(axis=1) < 40).sum())


def step_latencies(lab: LabApp, page: Page, n: int) -> list[float]:
    """Seconds from clicking Step until the page shows the new episode step, n times."""
    button = page.get_by_role("button", name="Step", exact=True)
    out = []
    for _ in range(n):
        target = lab.player.step + 1
        start = time.monotonic()
        button.click()
        page.get_by_text(re.compile(rf"episode step {target}\b")).wait_for(timeout=10_000)
        out.append(time.monotonic() - start)
    return out


def test_clicks_are_reflected_in_the_page_well_under_a_second_while_training(
    lab: LabApp, tab
) -> None:
    """Measured with the 3D canvas hidden: each Step also redraws the scene, and SwiftShader
    (software WebGL on this GPU-less, shared 2-core box) blocks the page while it draws — a
    cost of the test machine, not of the lab. The visible-canvas numbers are logged too."""
    page, _ = tab
    job = lab.jobs.jobs()[0]
    wait_until(lambda: job.status == "running", 60, "the worker to run")
    page.get_by_role("tab", name="Play").click()
    visible = step_latencies(lab, page, 3)
    style = page.add_style_tag(content="canvas { visibility: hidden }")
    hidden = step_latencies(lab, page, 5)
    style.evaluate("e => e.remove()")
    log.info(
        "click-to-page s while training: canvas hidden %s, shown %s",
        [f"{s:.3f}" for s in hidden],
        [f"{s:.3f}" for s in visible],
    )
    assert job.status == "running"
    assert sorted(hidden)[len(hidden) // 2] < 1.0, hidden


def test_an_older_checkpoint_chosen_on_the_page_survives_the_next_checkpoint(
    lab: LabApp, tab
) -> None:
    """With "Follow latest" on, a later checkpoint than the first drives; Home on the page's
    slider makes the first drive and unticks "Follow latest" in the page, and the next
    checkpoint the run writes does not take over."""
    page, _ = tab
    run = lab.jobs.jobs()[0].run
    wait_until(lambda: len(run.checkpoints()) >= 2, 90, "two checkpoints")
    first = f"{run.id}:{run.checkpoints()[0][1].name}"

    def a_later_one() -> bool:
        name = lab.player.policy_name
        return name.startswith(f"{run.id}:step_") and name != first

    wait_until(a_later_one, 10, "follow latest to drive a later checkpoint")
    follow = page.get_by_role("checkbox", name="Follow latest")
    assert follow.is_checked()
    slider = page.get_by_role("slider").first
    slider.focus()
    page.keyboard.press("Home")
    wait_until(lambda: lab.player.policy_name == first, 10, f"the policy of {first}")
    wait_until(lambda: not follow.is_checked(), 10, "Follow latest unticked in the page")
    count = len(run.checkpoints())
    wait_until(lambda: len(run.checkpoints()) > count, 120, "the next checkpoint")
    time.sleep(1.0)  # a few polls of the panel
    assert lab.player.policy_name == first


def test_stopping_the_lab_leaves_no_worker_behind(lab: LabApp) -> None:
    """(What Ctrl-C does in `lab serve`; it also frees the CPU for the tests after it.)"""
    jobs = lab.jobs.jobs()
    lab.jobs.shutdown()
    assert jobs and not any(j.alive for j in jobs)


def test_dragging_an_obstacle_with_the_gizmo_changes_the_world(lab: LabApp, tab) -> None:
    page, client = tab
    ob = lab.doc.data["obstacles"][2]
    centre = (ob["x"], ob["y"], 0.25)

    def clicked() -> bool:
        page.mouse.click(*project(client, centre))
        return lab.editor.selected == "obstacle:2"

    wait_until(clicked, 20, "the click to select the obstacle")
    a = project(client, (ob["x"] + 0.25, ob["y"], 0.26))  # on the gizmo's x arrow
    b = project(client, (ob["x"] + 0.55, ob["y"], 0.26))

    def dragged() -> bool:
        settle(page)  # the gizmo must be drawn before the pointer can grab it
        page.mouse.move(*a)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(a[0] + (b[0] - a[0]) * k / 10, a[1] + (b[1] - a[1]) * k / 10)
            time.sleep(0.03)
        page.mouse.up()
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if abs(lab.player.env.world.obstacles[2].x - ob["x"] - 0.3) < 0.03:
                return True
            time.sleep(0.05)
        return False

    wait_until(dragged, 20, "the obstacle to move 0.3 m along x in the sim")
    assert lab.player.env.world.obstacles[2].y == pytest.approx(ob["y"], abs=0.01)
    lab.player.play()
