"""The stress map panel: painting, recomputing after an edit (timed), replaying a cell."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from lab.server import StressMap, shipped_policy
from lab.ui.app import LabApp
from lab.ui.stress_panel import ALPHA, paint, summary, wedge_index
from tests.ui.conftest import running_lab
from tests.ui.helpers import node, wait_for

log = logging.getLogger(__name__)
GOAL, COLLISION, TIMEOUT = (StressMap.CODES[k] for k in ("goal", "collision", "timeout"))


def small_map() -> StressMap:
    """2 × 3 cells, 4 headings: cell (0, 0) blocked, heading 0 of cell (1, 0) collides."""
    outcome = np.full((2, 3, 4), GOAL, dtype=np.int8)
    outcome[0, 0] = StressMap.BLOCKED
    outcome[0, 1, 0] = COLLISION
    outcome[1, 2, 2] = TIMEOUT
    steps = np.where(outcome == StressMap.BLOCKED, 0, 40).astype(np.int32)
    return StressMap(
        kind="start",
        xs=np.array([-1.0, 0.0, 1.0]),
        ys=np.array([-0.5, 0.5]),
        yaws=np.arange(4) * np.pi / 2,
        outcome=outcome,
        steps=steps,
        fixed={"x": 0.0, "y": 0.0},
        max_steps=100,
        wall_s=0.5,
        taken=np.zeros((40, 21, 2), dtype=np.float32),
    )


def test_paint_puts_cells_where_they_are_and_wedges_where_they_face() -> None:
    m = small_map()
    px = 12
    image = paint(m, px)
    assert image.shape == (2 * px, 3 * px, 4) and image.dtype == np.uint8
    assert (image[:px, :px, 3] == 0).all()  # row 0 is −y: the blocked cell (0, 0)
    right = image[px // 2, px + px - 3]  # cell (1, 0), right wedge = heading 0 (+x)
    left = image[px // 2, px + 2]  # cell (1, 0), left wedge = heading 2
    assert tuple(right[:3]) == (215, 48, 39) and right[3] == ALPHA
    assert left[1] > left[0]  # green: reached the goal
    top = image[px + 2, 2 * px + px // 2]  # cell (2, 1), heading 1 (+y) wedge
    bottom = image[2 * px - 3, 2 * px + px // 2]
    assert top[1] > top[0] and tuple(bottom[:3]) == tuple(top[:3])
    assert tuple(image[px + px // 2, 2 * px + 2][:3]) == (245, 170, 30)  # heading 2: timeout
    assert wedge_index(np.array(0.3), np.array(0.01), 4) == 0
    assert wedge_index(np.array(-0.01), np.array(0.3), 4) == 1
    assert "Success 90%" in summary(m)  # 18 of 20 episodes
    assert m.episodes == 20 and m.count("goal") == 18


@pytest.fixture
def shipped_app(tmp_path: Path) -> Iterator[LabApp]:
    """The lab on cluttered with the shipped policy, paused."""
    with running_lab(tmp_path / "runs", shipped_policy("default").path) as app:
        app.start(play=False)
        yield app


def test_the_map_is_drawn_recomputed_after_an_edit_and_replays_a_cell(shipped_app) -> None:
    app = shipped_app
    panel = app.stress
    app.doc.set_random_start_goal(False)  # the thesis pair: a fixed goal the map aims at
    panel.mode.value = "Starts → goal"
    wait_for(lambda: panel.maps_drawn >= 1, 60, "the first map")
    first = panel.map
    assert first is not None and first.kind == "start"
    assert first.outcome.shape == (25, 24, 4)  # 3.7 × 3.85 m: square cells
    assert first.fixed == {"x": 1.0, "y": 1.0}
    assert "Success" in panel.status_md.content
    image = node(app, "/stress/map")
    assert image.visible

    # Move obstacle 0 onto cells that were free: they go bare and the map changes.
    ob = app.doc.data["obstacles"][0]
    free = np.argwhere(first.outcome[..., 0] != StressMap.BLOCKED)
    iy, ix = free[len(free) // 3]
    x, y = float(first.xs[ix]), float(first.ys[iy])
    edited = time.monotonic()
    app.doc.place("obstacle:0", x, y, 0.0)
    wait_for(lambda: panel.maps_drawn >= 2, 30, "the map after the edit")
    latency = panel.computed_at - edited
    log.info("stress map after an edit: %.2f s (map %.2f s)", latency, panel.map.wall_s)
    # 2 s is the aim (experiments/ui/stress_map_timing.py: 1.95 s median at load 7); the bound
    # leaves room for this shared 2-core machine under load, and still catches queued maps
    assert latency < 5.0
    second = panel.map
    assert second.outcome[iy, ix, 0] == StressMap.BLOCKED
    assert not np.array_equal(first.outcome, second.outcome)
    assert ob != app.doc.data["obstacles"][0]

    # Click-equivalent: replay one cell's episode; the player repeats it step for step.
    cell = np.argwhere(second.outcome[..., 0] == GOAL)[0]
    cy, cx = int(cell[0]), int(cell[1])
    assert panel.replay_at(float(second.xs[cx]) + 0.01, float(second.ys[cy]))
    start, goal = second.episode(cx, cy, 0)
    assert app.player.replaying
    assert app.player.episode[0] == pytest.approx(start)
    assert app.player.episode[1] == pytest.approx(goal)
    app.player.pause()
    for _ in range(int(second.steps[cy, cx, 0])):
        app.player.step_once()
    assert app.player.counts["goal"] == 1 and app.player.step == second.steps[cy, cx, 0]
    assert not panel.replay_at(99.0, 0.0)  # off the grid: nothing


def test_off_and_no_policy(app) -> None:
    app.stress.mode.value = "Goals from start"
    assert "No policy is driving" in app.stress.status_md.content
    app.stress.mode.value = "Off"
    assert app.stress.status_md.content.startswith("Off")
    assert app.stress.map is None
