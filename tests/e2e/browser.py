"""Headless Chromium for the lab's browser tests (Debian's chromium driven by PyPI playwright).

WebGL runs in SwiftShader (software), so the 3D canvas really renders without a GPU. `project`
maps a world point to canvas pixels with the camera the browser reported to the server, which is
how the tests find an obstacle or a gizmo handle to click and drag.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser
from playwright.sync_api import Browser, Page, Playwright

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
]
VIEWPORT = {"width": 960, "height": 600}


def launch(p: Playwright) -> Browser:
    """Chromium with a fresh temporary profile (playwright makes one per launch)."""
    return p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)


def wait_until(predicate: Callable[[], object], timeout: float, what: str) -> None:
    """Poll ``predicate`` every 50 ms until it is truthy; fail naming ``what`` on timeout."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)


def open_lab(browser: Browser, server: viser.ViserServer) -> tuple[Page, viser.ClientHandle]:
    """A new tab (its own browser context) on the lab; returns once viser registered it,
    i.e. after its first camera message, and the page draws promptly."""
    return tab_ready(server, *start_tab(browser, server))


def start_tab(browser: Browser, server: viser.ViserServer) -> tuple[Page, set[int]]:
    """Begin loading the lab in a new tab (its own browser context) without waiting for it;
    pass the result to `tab_ready`."""
    known = set(server.get_clients())
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(f"http://127.0.0.1:{server.get_port()}", wait_until="commit")
    return page, known


def tab_ready(
    server: viser.ViserServer, page: Page, known: set[int]
) -> tuple[Page, viser.ClientHandle]:
    """Wait until the tab `start_tab` opened is registered and settled."""
    wait_until(lambda: set(server.get_clients()) - known, 120, "the tab to register")
    (client_id,) = set(server.get_clients()) - known
    client = server.get_clients()[client_id]
    wait_until(lambda: client.camera.update_timestamp > 0, 10, "the tab's camera")
    settle(page, timeout=120)
    return page, client


def settle(page: Page, timeout: float = 30) -> None:
    """Wait until the page draws frames promptly again (after a scene change)."""
    wait_until(lambda: _frame_time(page) < 0.15, timeout, "the page to settle")


def _frame_time(page: Page) -> float:
    """Seconds for the page to produce an animation frame. SwiftShader compiles the scene's
    shaders on first use, which blocks the page for tens of seconds on a busy machine."""
    start = time.monotonic()
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return time.monotonic() - start


def project(client: viser.ClientHandle, point: tuple[float, float, float]) -> tuple[float, float]:
    """Canvas pixel (u, v) of a world point, from the camera the tab reported (OpenCV frame:
    +z forward, +y down; viser's fov is vertical)."""
    cam = client.camera
    rotation = viser.transforms.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = rotation.T @ (np.asarray(point, dtype=float) - np.asarray(cam.position))
    focal = cam.image_height / 2 / np.tan(cam.fov / 2)
    return (cam.image_width / 2 + focal * p[0] / p[2], cam.image_height / 2 + focal * p[1] / p[2])


def canvas_is_rendered(png: bytes) -> bool:
    """True when a screenshot holds a real picture: many distinct colours, not one flat fill."""
    from io import BytesIO

    from PIL import Image

    pixels = np.asarray(Image.open(BytesIO(png)).convert("RGB")).reshape(-1, 3)
    return len(np.unique(pixels[::7], axis=0)) > 200 and float(pixels.std()) > 10.0
