"""``lab serve`` as a user runs it: a subprocess, a page on its websocket, Ctrl-C.

The page is `WireClient` (tests/ui/wire.py): it reads what the server sends a browser and sends
what a browser sends, so the lab is seen and driven only from outside its process. Ctrl-C is a
SIGINT to the whole process group, as a terminal sends it (the training worker gets it too).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lab.sim import World
from tests.ui.helpers import wait_for
from tests.ui.wire import WireClient

LAB = [str(Path(sys.executable).with_name("lab"))]  # the venv's `lab` command
LOCALHOST_HEX = "0100007F"  # 127.0.0.1 as /proc/net/tcp writes it


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def session_pids(sid: int) -> set[int]:
    """Live (not zombie) processes of session ``sid``: the lab and everything it started."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        state, _ppid, _pgrp, session = text.rpartition(")")[2].split()[:4]
        if int(session) == sid and state != "Z":
            found.add(int(stat.parent.name))
    return found


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a socket listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, _remote, state = line.split()[1:4]
            address, _, hex_port = local.partition(":")
            if state == "0A" and int(hex_port, 16) == port:
                found.add(address)
    return found


def run_status(runs: Path) -> dict:
    """status.json of the one run under ``runs`` ({} before there is one)."""
    found = list(runs.glob("*/status.json"))
    return json.loads(found[0].read_text()) if found else {}


@pytest.fixture
def serve(tmp_path: Path):
    """Start ``lab serve`` with the given arguments in its own session; yields a starter
    returning (process, stdout file). Whatever is left of it is killed afterwards."""
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> tuple[subprocess.Popen, Path]:
        out = tmp_path / f"out{len(procs)}.txt"
        with out.open("w") as stdout, (tmp_path / f"err{len(procs)}.txt").open("w") as stderr:
            proc = subprocess.Popen(
                [*LAB, "serve", *args], stdout=stdout, stderr=stderr, start_new_session=True
            )
        procs.append(proc)
        return proc, out

    yield start
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_serve_opens_playing_trains_and_stops_cleanly_on_ctrl_c(serve, tmp_path: Path) -> None:
    port, runs = free_port(), tmp_path / "runs"
    proc, out = serve("--port", str(port), "--world", "empty", "--runs", str(runs))
    prefix = "Mapless Lab: open "
    wait_for(lambda: prefix in out.read_text() or proc.poll() is not None, 60, "the URL")
    (line,) = [x for x in out.read_text().splitlines() if x.startswith(prefix)]
    url = line.removeprefix(prefix).split()[0]
    assert url == f"http://127.0.0.1:{port}"  # the default host
    assert listening_addresses(port) == {LOCALHOST_HEX}  # and only there

    with WireClient(url) as page:
        page.wait_for(lambda: page.shows("Driving: shipped policy · generalist.pt"), 30, "policy")
        assert page.element("Preset")["value"] == "empty"  # the world it was asked for
        page.wait_for(lambda: page.moves.get("/robot", 0) >= 3, 10, "the robot to drive")

        page.set("Parallel envs", 1)
        page.click("Start")
        page.wait_for(lambda: run_status(runs).get("status") == "running", 90, "training")
        page.wait_for(lambda: page.shows(": running · step"), 30, "the run's progress")
    worker = run_status(runs)["pid"]
    lab = session_pids(proc.pid)
    assert worker in lab and proc.pid in lab

    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in the terminal
    start = time.monotonic()
    code = proc.wait(timeout=60)
    took = time.monotonic() - start
    assert code == 0
    assert took < 10, f"took {took:.1f} s to stop"
    wait_for(lambda: not session_pids(proc.pid), 10, f"no process left of {lab}")
    status = run_status(runs)
    assert status["status"] == "stopped" and status.get("error") is None, status


@pytest.mark.parametrize("case", ["unknown name", "bad file"])
def test_a_bad_world_is_one_clear_line_and_exit_2(serve, tmp_path: Path, case: str) -> None:
    if case == "unknown name":
        world, expect = "no-such-world", ["no-such-world", *World.presets()]
    else:
        circle = {"kind": "circle", "x": 0.0, "y": 0.0, "radius": -1.0}
        bad = {**World.preset("empty").to_dict(), "obstacles": [circle]}
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(bad))
        world, expect = str(path), [str(path), "obstacles[0].radius"]
    proc, _ = serve("--port", str(free_port()), "--world", world)
    assert proc.wait(timeout=60) == 2
    lines = (tmp_path / "err0.txt").read_text().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lab serve: error: "), lines
    assert all(word in lines[0] for word in expect), lines[0]
    assert "viser" not in (tmp_path / "out0.txt").read_text()  # refused before serving
