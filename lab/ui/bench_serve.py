"""`lab bench serve`: the lab under load — N pages connected while a run trains.

It starts ``lab serve`` as its own process (on a free port, a throwaway runs folder), connects
``clients`` pages over the websocket (lab/ui/wire_protocol.py; each page in its own thread, as
a browser tab is its own program), starts a training run from the first page's Train tab (one
env, the form's defaults, budget far past the benchmark), waits until it trains, puts the shipped
policy back on screen (the Runs list), then for
``seconds`` measures, per page:

* **playback rate**: websocket frames per second that move the robot (``/robot...`` nodes);
* **control latency**: every `CONTROL_EVERY_S` the first page moves the "Speed (×)" slider (a
  real control), and each other page records when the new value reaches it.

The targets (issue 14): playback >= `MIN_PLAYBACK_HZ` on every page, every control change on
every page within `MAX_CONTROL_LATENCY_S`. The JSON also records the machine's load average
before and after and the training run's steps/s, since on a shared machine the numbers depend
on what else runs.
"""

from __future__ import annotations

import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from websockets.exceptions import ConnectionClosed

from lab.server.errors import ParameterError
from lab.ui.training_panel import SHIPPED
from lab.ui.wire_protocol import CAMERA, decode, encode, open_page

MIN_PLAYBACK_HZ = 15.0
MAX_CONTROL_LATENCY_S = 0.5
CONTROL_EVERY_S = 1.0
CONTROL = "Speed (×)"
SPEEDS = (1.0, 1.5)


class _Page:
    """One connected page: records robot frames and the arrival of control values, and
    acknowledges each frame as a browser tab does once it has drawn it."""

    def __init__(self, url: str) -> None:
        self.ws = open_page(url)
        self.labels: dict[str, str] = {}  # GUI label -> uuid
        self.values: dict[str, Any] = {}  # GUI uuid -> value
        self.texts: list[str] = []
        self.robot_frames: list[float] = []
        self.arrivals: list[tuple[float, str, Any]] = []  # (time, uuid, value) of GUI updates
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.ws.send(encode(CAMERA))
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                frame = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return
            now = time.monotonic()
            robot = False
            for m in decode(frame):
                kind = m["type"]
                if str(m.get("name", "")).startswith("/robot"):
                    robot = True
                if kind.startswith("Gui") and isinstance(m.get("props"), dict):
                    with self.lock:
                        label = m["props"].get("label")
                        if label:
                            self.labels.setdefault(label, m["uuid"])
                        self.values[m["uuid"]] = m.get("value")
                        if "_markdown" in m["props"]:
                            self.texts.append(m["props"]["_markdown"])
                elif kind == "LocalStorageGetItemRequestMessage":
                    # the lab's frame acknowledgement (lab/ui/pacing.py): a page answers once it
                    # has applied the frame, so this page answers as soon as it decoded it
                    self.ws.send(encode({"type": "LocalStorageGetItemResponseMessage",
                                         "value": None, "error": None,
                                         "request_uuid": m["request_uuid"]}))  # fmt: skip
                elif kind == "GuiUpdateMessage":
                    with self.lock:
                        value = m["updates"].get("value")
                        if "value" in m["updates"]:
                            self.values[m["uuid"]] = value
                            self.arrivals.append((now, m["uuid"], value))
                        if "_markdown" in m["updates"]:
                            self.texts.append(m["updates"]["_markdown"])
            if robot:
                self.robot_frames.append(now)

    def wait_for(self, what: str, predicate: Any, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                if predicate():
                    return
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"bench serve: timed out after {timeout:.0f} s waiting for {what}"
                )
            time.sleep(0.1)

    def uuid(self, label: str) -> str:
        self.wait_for(f"the {label!r} control", lambda: label in self.labels, 30)
        return self.labels[label]

    def set(self, label: str, value: Any) -> None:
        uuid = self.uuid(label)
        self.ws.send(
            encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})
        )

    def close(self) -> None:
        self._stop.set()
        self.ws.close()
        self.thread.join(timeout=5)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_lab(runs: Path, log: Path) -> tuple[subprocess.Popen, str]:
    port = _free_port()
    cmd = [sys.executable, "-m", "lab.cli", "serve", "--port", str(port), "--runs", str(runs)]
    with log.open("w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 120
    prefix = "Mapless Lab: open "
    while time.monotonic() < deadline:
        for line in log.read_text().splitlines():
            if line.startswith(prefix):
                return proc, line.removeprefix(prefix).split()[0]
        if proc.poll() is not None:
            raise RuntimeError(f"bench serve: lab serve exited:\n{log.read_text()}")
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("bench serve: lab serve did not start in 120 s")


def _summary(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"min": None, "median": None, "max": None}
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def run_serve_benchmark(clients: int = 8, seconds: float = 20.0) -> dict[str, Any]:
    """Measure playback rate and control latency for ``clients`` pages while a run trains."""
    if clients < 2:
        raise ParameterError(
            "clients", f"must be >= 2 (one page moves a control, others see it), got {clients}"
        )
    if seconds <= 0:
        raise ParameterError("seconds", f"must be > 0, got {seconds}")
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="lab-bench-serve-") as tmp:
        runs = Path(tmp) / "runs"
        proc, url = _start_lab(runs, Path(tmp) / "serve.log")
        pages: list[_Page] = []
        try:
            pages = [_Page(url) for _ in range(clients)]
            first = pages[0]
            first.set("Total steps", 10_000_000)
            first.set("Parallel envs", 1)
            time.sleep(0.5)
            first.set("Start", True)
            first.wait_for(
                "the run to train", lambda: any(": running · step" in t for t in first.texts), 120
            )
            # back to the shipped policy on screen: a fresh run's checkpoints barely move the
            # robot, and viser sends nothing for a robot that stands still
            first.set("Runs", SHIPPED)
            time.sleep(1.0)
            speed = first.uuid(CONTROL)
            for p in pages:
                p.robot_frames.clear()
            step0 = _trained_step(runs)
            t0 = time.monotonic()
            changes: list[tuple[float, float]] = []
            k = 0
            while time.monotonic() - t0 < seconds:
                k += 1
                value = SPEEDS[k % 2]
                changes.append((time.monotonic(), value))
                first.ws.send(encode({"type": "GuiUpdateMessage", "uuid": speed,
                                      "updates": {"value": value}}))  # fmt: skip
                time.sleep(CONTROL_EVERY_S)
            t1 = time.monotonic()
            time.sleep(MAX_CONTROL_LATENCY_S * 4)  # let the last change arrive (or not)
            rates = [sum(t0 <= t <= t1 for t in p.robot_frames) / (t1 - t0) for p in pages]
            latencies, missed = [], 0
            for sent, value in changes:
                for p in pages[1:]:
                    with p.lock:
                        got = [
                            t for t, u, v in p.arrivals if u == speed and v == value and t >= sent
                        ]
                    if got:
                        latencies.append(min(got) - sent)
                    else:
                        missed += 1
            status = _run_status(runs)
            status["steps_per_s"] = round((_trained_step(runs) - step0) / (t1 - t0), 1)
        finally:
            for p in pages:
                p.close()
            proc.terminate()
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
    latency = _summary(latencies)
    if latencies:
        latency["p95"] = sorted(latencies)[max(0, round(0.95 * len(latencies)) - 1)]
    return {
        "clients": clients,
        "seconds": round(t1 - t0, 2),
        "playback_hz": {**_summary(rates), "per_client": [round(r, 2) for r in rates]},
        "control_latency_s": {
            **latency,
            "changes": len(changes),
            "deliveries": len(latencies),
            "missed": missed,
        },
        "training": status,
        "targets": {
            "playback_hz_min": MIN_PLAYBACK_HZ,
            "control_latency_s_max": MAX_CONTROL_LATENCY_S,
        },
        "meets_targets": bool(rates)
        and min(rates) >= MIN_PLAYBACK_HZ
        and missed == 0
        and bool(latencies)
        and max(latencies) < MAX_CONTROL_LATENCY_S,
        "load_avg_before": [round(x, 2) for x in load_before],
        "load_avg_after": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }


def _run_status(runs: Path) -> dict[str, Any]:
    """The benchmark run's id and status (status.json)."""
    found = sorted(runs.glob("*/status.json"))
    if not found:
        return {}
    st = json.loads(found[0].read_text())
    return {"run": found[0].parent.name, "status": st.get("status")}


def _trained_step(runs: Path) -> int:
    """The last step the benchmark run wrote to its metric files (episodes.csv, train.csv)."""
    last = 0
    for table in (t for name in ("episodes", "train") for t in runs.glob(f"*/{name}.csv")):
        lines = table.read_text().splitlines()
        for line in reversed(lines[1:]):
            head = line.split(",", 1)[0]
            if head.isdigit():
                last = max(last, int(head))
                break
    return last


def _f(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def format_table(result: dict[str, Any]) -> str:
    """The benchmark as a few readable lines."""
    pb, lat = result["playback_hz"], result["control_latency_s"]
    return "\n".join(
        [
            f"{result['clients']} pages for {result['seconds']} s while run "
            f"{result['training'].get('run')} trained "
            f"({result['training'].get('steps_per_s')} steps/s)",
            f"playback per page: min {_f(pb['min'], 1)} Hz, median {_f(pb['median'], 1)} Hz "
            f"(target >= {MIN_PLAYBACK_HZ:g})",
            f"control change to every page: median {_f(lat['median'], 3)} s, "
            f"max {_f(lat['max'], 3)} s, "
            f"missed {lat['missed']} (target < {MAX_CONTROL_LATENCY_S:g} s)",
            f"load average {result['load_avg_before']} -> {result['load_avg_after']} "
            f"on {result['cpus']} CPUs; meets targets: {result['meets_targets']}",
        ]
    )
