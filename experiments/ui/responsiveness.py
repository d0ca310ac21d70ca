"""How quick the lab feels in a real browser: painted frames per second and click latency,
with the shipped policy playing in two tabs, idle and while a run trains.

    PYTHONPATH=$PWD .venv/bin/python experiments/ui/responsiveness.py --label after \
        -o experiments/ui/after.json

Two headless Chromium tabs (Debian's chromium, SwiftShader WebGL: no GPU) open the lab, both
on the Play tab with the 3D view showing and the robot driving. In the first tab it measures

* **painted fps**: ``requestAnimationFrame`` callbacks per second over ``--seconds``. The page
  applies viser's messages and renders the scene inside these callbacks, so when drawing the
  scene costs more than a frame the count drops: this is the rate the user sees the page
  update at, whatever the server sends;
* **click latency**: from a real click on Pause (or Play) until the page's Playback text says
  "paused" (or "playing"), ``--clicks`` times, alternating;

first with nothing training ("idle"), then while a TD3 run started from the Train form
trains in its worker process ("training"; the shipped policy chosen again in the runs list,
so the robot keeps driving, as in issue 13's report). It writes both, with the machine's load
average, as JSON. It only uses what every version of the lab has (LabApp, the form, the Play
tab), so the same script measures an older checkout (put that checkout first on PYTHONPATH).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import tempfile
import time
from pathlib import Path

import viser
from playwright.sync_api import Page, sync_playwright

from lab.sim import World
from lab.ui.app import LabApp

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--no-first-run",
    "--disable-background-networking",
]
VIEWPORT = {"width": 960, "height": 600}
COUNT_FRAMES = """s => new Promise(done => {
  let n = 0; const end = performance.now() + s * 1000;
  const tick = () => { n += 1; if (performance.now() < end) requestAnimationFrame(tick);
                       else done(n / s); };
  requestAnimationFrame(tick); })"""


def wait_until(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)


def open_tab(browser, app: LabApp) -> Page:
    known = set(app.server.get_clients())
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(f"http://127.0.0.1:{app.server.get_port()}", wait_until="commit")
    wait_until(lambda: set(app.server.get_clients()) - known, 180, "the tab to connect")
    page.get_by_role("button", name="Pause", exact=True).wait_for(timeout=180_000)
    return page


def click_latencies(page: Page, clicks: int) -> list[float]:
    """Seconds from clicking Pause / Play until the page's text shows the new state."""
    out = []
    for i in range(clicks):
        button, state = ("Pause", "paused at") if i % 2 == 0 else ("Play", "playing at")
        target = page.get_by_role("button", name=button, exact=True)
        start = time.monotonic()
        target.click(timeout=60_000)
        page.get_by_text(state).first.wait_for(timeout=60_000)
        out.append(round(time.monotonic() - start, 3))
        time.sleep(0.5)
    return out


def phase(page: Page, app: LabApp, seconds: float, clicks: int) -> dict:
    app.player.play()
    time.sleep(2.0)
    fps = page.evaluate(COUNT_FRAMES, seconds)
    latencies = click_latencies(page, clicks)
    app.player.play()
    return {
        "painted_fps": round(fps, 2),
        "click_s": latencies,
        "click_median_s": round(statistics.median(latencies), 3),
        "load_avg_1m": round(os.getloadavg()[0], 2),
    }


def measure(label: str, seconds: float, clicks: int, shipped: Path | None = None) -> dict:
    load_before = [round(v, 2) for v in os.getloadavg()]
    runs = Path(tempfile.mkdtemp()) / "runs"
    port = random.randint(20000, 40000)  # viser moves up from it when taken
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    app = LabApp(server, World.preset("cluttered"), runs_dir=runs, shipped_policy=shipped)
    app.start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            page, _other = open_tab(browser, app), open_tab(browser, app)
            time.sleep(10.0)  # SwiftShader compiles the scene's shaders on first use
            idle = phase(page, app, seconds, clicks)
            t = app.training
            t.algo.value, t.total_steps.value, t.num_envs.value = "td3", 200_000, 2
            t.start_button.value = True  # as the Start button's click does
            (job,) = app.jobs.jobs()
            t.runs.value = t.runs.options[0]  # Start shows the new run: back to the shipped
            wait_until(lambda: job.status == "running" and job.progress.step > 0, 120, "steps")
            training = phase(page, app, seconds, clicks)
            training["train_steps_per_s"] = round(app.jobs.progress(job.id).steps_per_s, 1)
            browser.close()
    finally:
        app.close()
        server.stop()
    return {
        "label": label,
        "what": "two headless Chromium tabs (SwiftShader), shipped policy playing at 1x",
        "cpus": os.cpu_count(),
        "load_avg_1m_5m_15m_before": list(load_before),
        "load_avg_1m_5m_15m_after": [round(v, 2) for v in os.getloadavg()],
        "idle": idle,
        "training": training,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--label", required=True, help="what is measured (e.g. before, after)")
    parser.add_argument("-o", "--out", type=Path, required=True, help="JSON file to write")
    parser.add_argument("--seconds", type=float, default=8.0, help="frame-count window (s)")
    parser.add_argument("--clicks", type=int, default=6, help="clicks per phase")
    parser.add_argument(
        "--shipped",
        type=Path,
        default=None,
        help="the policy that drives (default: the lab's own; a checkout from before the "
        "policies were package data needs its experiments/policies/default.pt)",
    )
    args = parser.parse_args()
    result = measure(args.label, args.seconds, args.clicks, args.shipped)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
