"""The lab's tools in real headless Chromium: the stress map (chosen in the page, painted on the
floor, repainted after an obstacle moves: the floor it left shows the new map's colours), Esc
cancelling an armed "Add", the last episode downloaded as a GIF."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Browser, Page

from lab.server import StressMap, shipped_policy
from lab.ui.app import LabApp
from tests.e2e.browser import CHROMIUM, open_lab, project, settle, wait_until
from tests.e2e.conftest import paused_lab

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]
log = logging.getLogger(__name__)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LabApp]:
    """The lab on cluttered with the shipped policy and the thesis start/goal, paused."""
    root = tmp_path_factory.mktemp("lab")
    shipped = shipped_policy("default").path
    with paused_lab(root, shipped=shipped, random_start_goal=False) as app:
        yield app


def top_down(page: Page, client) -> None:
    """Look straight down on the arena (the map's cells then project simply)."""
    client.camera.up_direction = (0.0, 1.0, 0.0)
    client.camera.position = (0.0, 0.0, 6.5)
    client.camera.look_at = (0.0, 0.0, 0.0)
    wait_until(lambda: abs(client.camera.position[2] - 6.5) < 1e-3, 10, "the camera")
    settle(page)


def pixels(page: Page) -> np.ndarray:
    png = page.locator("canvas").first.screenshot(timeout=90_000)
    return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)


def map_coloured(patch: np.ndarray) -> bool:
    """Most of a pixel patch [k, k, 3] is green (goal), red (collision) or amber (timeout) —
    not floor white, not obstacle blue-grey (the map is lit, so colours come out darker)."""
    r, g, b = patch.reshape(-1, 3).T
    return bool(np.mean((g - b > 25) | (r - b > 80)) > 0.5)


@pytest.fixture(scope="module")
def tab(browser: Browser, lab: LabApp):
    return open_lab(browser, lab.server)


def test_esc_cancels_an_armed_add(lab: LabApp, tab) -> None:
    page, _ = tab
    page.get_by_role("tab", name="Edit").click()
    page.get_by_role("button", name="Add circle").click()
    wait_until(lambda: lab.editor.armed == "circle", 10, "the Add to arm")
    wait_until(lambda: page.get_by_role("button", name="Cancel add").is_visible(), 10, "Cancel")
    page.keyboard.press("Escape")
    wait_until(lambda: lab.editor.armed is None, 10, "Esc to cancel the Add")
    assert not lab.editor.cancel_add_button.visible


def test_the_stress_map_appears_and_changes_after_an_obstacle_moves(lab: LabApp, tab) -> None:
    page, client = tab
    page.get_by_role("tab", name="Stress").click()
    page.get_by_label("Map").first.click()
    page.get_by_role("option", name="Starts → goal").click()
    wait_until(lambda: lab.stress.maps_drawn >= 1, 60, "the first map")
    first = lab.stress.map
    assert first is not None and lab.stress.mode.value == "Starts → goal"
    wait_until(lambda: "Success" in page.inner_text("body"), 20, "the success rate in the page")
    top_down(page, client)

    # A free cell far from everything shows the map's colour in the page.
    circles = [(i, o) for i, o in enumerate(lab.doc.data["obstacles"]) if o["kind"] == "circle"]
    ob_index, ob = max(circles, key=lambda c: c[1]["radius"])
    image = pixels(page)
    cam = client.camera
    scale = np.array([image.shape[1] / cam.image_width, image.shape[0] / cam.image_height])

    def at(x: float, y: float) -> np.ndarray:
        u, v = (np.asarray(project(client, (x, y, 0.0))) * scale).astype(int)
        return image[v - 2 : v + 3, u - 2 : u + 3]

    goal_cells = np.argwhere(first.outcome[..., 0] == StressMap.CODES["goal"])
    iy, ix = goal_cells[len(goal_cells) // 2]
    # a wedge's middle, clear of the cell seams
    dx = (first.xs[1] - first.xs[0]) * 0.3
    assert map_coloured(at(float(first.xs[ix]) + dx, float(first.ys[iy]))), "no map in the page"
    old = (float(ob["x"]), float(ob["y"]))
    assert not map_coloured(at(*old)), "the obstacle's floor should be bare (it stands there)"

    # Move that obstacle into a far corner: the map is recomputed by itself, and the floor it
    # left is painted in the page.
    target = (float(first.xs[2]), float(first.ys[-3]))
    moved_at = time.monotonic()
    lab.doc.place(f"obstacle:{ob_index}", *target, 0.0)
    wait_until(lambda: lab.stress.maps_drawn >= 2, 30, "the map after the move")
    log.info("map repainted %.2f s after the edit", lab.stress.computed_at - moved_at)
    second = lab.stress.map
    assert not np.array_equal(first.outcome, second.outcome)

    def painted_where_it_was() -> bool:
        nonlocal image
        image = pixels(page)
        return map_coloured(at(*old))

    wait_until(painted_where_it_was, 30, "the vacated floor to show the new map in the page")

    # A click on a cell in the page replays that cell's episode in the player.
    iy, ix = np.argwhere(second.outcome[..., 0] == StressMap.CODES["goal"])[-1]
    x, y = float(second.xs[ix]) + dx, float(second.ys[iy])  # heading 0's wedge (+x side)
    page.mouse.click(*(np.asarray(project(client, (x, y, 0.0))) * scale))
    wait_until(lambda: lab.player.replaying, 20, "the click to replay the cell's episode")
    start, goal = second.episode(int(ix), int(iy), 0)
    assert lab.player.episode[0] == pytest.approx(start)
    assert lab.player.episode[1] == pytest.approx(goal)
    lab.player.pause()


def test_the_last_episode_downloads_as_a_gif(lab: LabApp, tab) -> None:
    page, _ = tab
    lab.player.reset_episode()
    for _ in range(600):  # finish one episode (paused lab: step it)
        lab.player.step_once()
        if lab.inspector.log.last is not None:
            break
    ep = lab.inspector.log.last
    assert ep is not None
    page.get_by_role("tab", name="Play").click()
    page.get_by_text("Episode inspector").click()  # the folder opens
    button = page.get_by_role("button", name="Download last episode (GIF)")
    wait_until(button.is_enabled, 10, "the Download button to be enabled")
    with page.expect_download(timeout=60_000) as info:
        button.click()
    download = info.value
    assert download.suggested_filename == f"episode-{ep.outcome}-{ep.steps}steps.gif"
    data = Path(download.path()).read_bytes()
    assert data[:6] == b"GIF89a"
    assert Image.open(BytesIO(data)).n_frames == ep.steps + 1
