"""Helpers for the UI and browser tests: scripted policies, a tiny run's config, a server, the
scene nodes the app drew, waiting, and gizmo drags sent the way a browser sends them.

Drags go through viser's own gizmo message handlers, with the messages a browser sends (drag
start, pose updates, drag end), so the gizmo handle ends up where a browser would see it.
"""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
from viser._messages import TransformControlsDragEndMessage as End
from viser._messages import TransformControlsDragStartMessage as Start
from viser._messages import TransformControlsUpdateMessage

from lab.ui.app import LabApp
from lab.ui.shapes import yaw_quaternion

GIZMO = "/gizmo"


class Seeker:
    """Turns towards the goal bearing (from NavEnv's documented observation) and drives."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        bearing = float(np.arctan2(obs[-4], obs[-3]))
        forward = 1.0 if abs(bearing) < 0.5 else -1.0
        return np.array([forward, np.clip(2.0 * bearing, -1.0, 1.0)], dtype=np.float32)


class Straight:
    """Full speed ahead, never turning: ends in a wall or an obstacle."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.array([1.0, 0.0], dtype=np.float32)


TINY = {
    "world": {"preset": "cluttered"},
    "algo": {"name": "td3", "learning_starts": 100, "batch_size": 32, "hidden": [32, 32]},
    "train": {
        "total_steps": 600,
        "num_envs": 2,
        "checkpoint_every": 200,
        "eval_every": 300,
        "eval_episodes": 2,
        "log_every": 100,
    },
    "env": {"max_episode_steps": 50},
}


def wait_for(predicate: Callable[[], object], timeout: float = 60.0, what: str = "") -> None:
    """Poll ``predicate`` every 0.1 s until it holds; fail naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
        time.sleep(0.1)


def evaluate_here(app: LabApp, episodes: int) -> dict:
    """Press the Policy folder's "Evaluate here" for ``episodes`` and wait for its result."""
    app.policy.last_result = None
    app.policy.episodes.value = episodes
    app.policy.eval_button.value = True
    wait_for(lambda: app.policy.last_result is not None, 60, "the evaluation")
    return app.policy.last_result


def node(app: LabApp, name: str) -> Any:
    """The scene node ``name`` the app has drawn (a viser handle: its props are what a page
    is sent); KeyError when there is none."""
    return app.server.scene._handle_from_node_name[name]


def make_server() -> viser.ViserServer:
    """A viser server on a free port (it moves up from the one asked for when taken)."""
    return viser.ViserServer(host="127.0.0.1", port=random.randint(20000, 40000), verbose=False)


def grab(app: LabApp) -> None:
    """Start dragging the gizmo (the browser's drag-start message)."""
    asyncio.run(app.server.scene._handle_transform_controls_drag_start(0, Start(GIZMO)))


def move(app: LabApp, x: float, y: float, yaw: float = 0.0) -> None:
    """One pose update of a drag: the gizmo at floor point (x, y), turned to ``yaw``."""
    update = TransformControlsUpdateMessage(GIZMO, yaw_quaternion(yaw), (x, y, 0.26))
    asyncio.run(app.server.scene._handle_transform_controls_updates(0, update))


def release(app: LabApp) -> None:
    """Let go of the gizmo (the browser's drag-end message)."""
    asyncio.run(app.server.scene._handle_transform_controls_drag_end(0, End(GIZMO)))


def browser_drag(app: LabApp, path: list[tuple[float, float]], yaw: float = 0.0) -> None:
    """Grab the gizmo, move it through ``path`` (floor points) at ``yaw`` and let go."""
    grab(app)
    for x, y in path:
        move(app, x, y, yaw)
    release(app)


def gizmo_xy(app: LabApp) -> tuple[float, float]:
    """Where the gizmo stands on the floor."""
    assert app.editor.gizmo is not None
    x, y, _ = app.editor.gizmo.position
    return float(x), float(y)
