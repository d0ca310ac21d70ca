"""The LiDAR rays and the robot in one painted frame, read from three.js in real headless
Chromium while the robot drives (issue 13 item 2).

Every time the page renders, a hook on the scene (``scene.onBeforeRender``: after three.js has
updated the world matrices, before anything is drawn) records where the robot node is and where
every ray segment starts and ends — the pair that frame paints. The tests then hold each frame
to what a scan is: every ray starts at the robot as drawn in that frame and ends inside the
arena's walls. Rays taken at another step than the pose the robot is drawn at (the bug: a ray
fixed to a robot drawn between two steps swings its hit point past the walls) break one or the
other whenever the robot turns between steps.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator

import numpy as np
import pytest
from playwright.sync_api import Browser, Page

from lab.ui.app import LabApp
from tests.e2e.browser import CHROMIUM, open_lab, settle, wait_until
from tests.e2e.conftest import paused_lab

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]
log = logging.getLogger(__name__)

FRAMES = 60  # painted frames to check
ON_WALL = 0.01  # m: a hit point may sit this far past a wall's face (float32 in the page)

#: Installs the recorder. Positions come back in the lab's world frame (the robot's parent,
#: viser's root node, which turns the scene +z up): [[x, y], [[sx, sy, ex, ey], ...]].
RECORD = """(limit) => {
  const mutable = window.__viserMutable;
  const frames = (window.__labFrames = []);
  mutable.scene.onBeforeRender = () => {
    const node = mutable.nodeRefFromName["/robot"];
    const rays = mutable.nodeRefFromName["/rays"];
    if (!node || !rays || !node.parent || frames.length >= limit) return;
    let robot = node;  // the node itself, or the one instance of a batched mesh under it
    node.traverse((o) => {
      if (robot === node && o.getMatrixAt && o.instancesCount > 0) robot = o;
    });
    let line = null;
    rays.traverse((o) => { if (!line && o.geometry?.attributes?.instanceStart) line = o; });
    if (!line || !line.visible) return;
    const labFrame = node.parent.matrixWorld.clone().invert();
    const toLab = labFrame.clone().multiply(line.matrixWorld);
    const start = line.geometry.attributes.instanceStart;
    const end = line.geometry.attributes.instanceEnd;
    const v = line.position.clone().set(0, 0, 0);
    const instance = labFrame.clone().identity();
    if (robot !== node) robot.getMatrixAt(0, instance);
    const drawn = labFrame.clone().multiply(robot.matrixWorld).multiply(instance);
    const at = v.clone().applyMatrix4(drawn);
    const segments = [];
    for (let i = 0; i < start.count; i++) {
      v.fromBufferAttribute(start, i).applyMatrix4(toLab);
      const [sx, sy] = [v.x, v.y];
      v.fromBufferAttribute(end, i).applyMatrix4(toLab);
      segments.push([sx, sy, v.x, v.y]);
    }
    frames.push([[at.x, at.y], segments]);
  };
}"""


class Circler:
    """Drives a tight circle (0.22 m/s, 1.7 rad/s): the robot turns ~0.17 rad every step, so
    a ray taken at another step than the drawn pose misses its hit point by up to ~0.5 m."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.array([1.0, 0.6], dtype=np.float32)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LabApp]:
    """The lab on cluttered (random starts) with the circling robot, paused."""
    with paused_lab(tmp_path_factory.mktemp("lab"), driver=Circler()) as app:
        yield app


def painted_frames(page: Page, lab: LabApp) -> list[tuple[np.ndarray, np.ndarray]]:
    """(robot xy, ray segments [n, 4]) of FRAMES frames the page painted while playing."""
    page.evaluate(RECORD, FRAMES)
    lab.player.play()
    try:
        wait_until(
            lambda: page.evaluate("window.__labFrames.length") >= FRAMES,
            120,
            f"{FRAMES} painted frames",
        )
    finally:
        lab.player.pause()
    frames = page.evaluate("window.__labFrames")
    return [(np.asarray(r, dtype=float), np.asarray(s, dtype=float)) for r, s in frames]


def test_every_painted_ray_starts_at_the_drawn_robot_and_ends_inside_the_walls(
    browser: Browser, lab: LabApp
) -> None:
    page, _ = open_lab(browser, lab.server)
    settle(page, timeout=120)
    frames = painted_frames(page, lab)
    robots = np.array([robot for robot, _ in frames])
    moved = np.linalg.norm(np.diff(robots, axis=0), axis=1)
    poses = (moved > 1e-4).sum() + 1  # a page also repaints frames no message changed
    assert poses >= FRAMES // 4 and moved.sum() > 0.3, f"{poses} poses, {moved.sum():.2f} m"
    beams = len(lab.player.env.unwrapped.beam_angles)
    half = np.array([lab.doc.world.arena.width, lab.doc.world.arena.height]) / 2
    worst_start, worst_out = 0.0, 0.0
    for k, (robot, segments) in enumerate(frames):
        assert segments.shape == (beams, 4), f"frame {k}: {segments.shape}"
        start_off = float(np.abs(segments[:, :2] - robot).max())
        outside = float((np.abs(segments[:, 2:]) - half).max())
        worst_start, worst_out = max(worst_start, start_off), max(worst_out, outside)
        assert start_off < 1e-3, f"frame {k}: rays start {start_off:.3f} m from the robot"
        assert outside < ON_WALL, f"frame {k}: a ray ends {outside:.3f} m past the wall"
    log.info(
        "%d painted frames, %d robot poses, moved %.2f m: rays start <= %.1e m from it, "
        "end <= %.4f m past the walls' faces",
        len(frames),
        poses,
        moved.sum(),
        worst_start,
        worst_out,
    )
