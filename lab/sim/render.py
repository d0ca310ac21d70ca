"""Top-down ``rgb_array`` frames of one env: arena, obstacles, goal, LiDAR rays, path, robot.

Drawn with Pillow's ImageDraw (already a dependency) into a fixed-size image, so a frame costs
well under a millisecond-scale training step for the preset worlds (see
``tests/sim/test_render.py`` for the measured bound). Pixels: +x to the right, +y up, the
arena filling the image with a small margin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from lab.sim.kernels import P_GOAL
from lab.sim.shapes import Arena, Box, Circle, Obstacle, Polygon, Segment
from lab.sim.world import World

RENDER_PIXELS = 480  # the longer side of a frame
MARGIN = 8  # px around the arena

BACKGROUND = (250, 250, 247)
FLOOR = (236, 238, 232)
WALL = (60, 60, 60)
OBSTACLE = (110, 116, 128)
MOVING = (196, 120, 52)
GOAL = (46, 160, 67)
RAY = (231, 76, 60)
PATH = (52, 101, 164)
ROBOT = (33, 33, 33)
HEADING = (255, 255, 255)


@dataclass(frozen=True)
class Frame:
    """What one frame shows (world coordinates in metres)."""

    arena: Arena
    obstacles: Sequence[Obstacle]
    pose: tuple[float, float, float]
    goal: tuple[float, float]
    goal_radius: float
    robot_radius: float
    ranges: np.ndarray  # m, one per beam
    beam_angles: np.ndarray  # rad, robot frame
    path: Sequence[tuple[float, float]]


def frame_size(arena: Arena) -> tuple[int, int]:
    """(width, height) in pixels of a frame of this arena (even numbers, as video codecs
    want)."""
    scale = _scale(arena)
    w = round(arena.width * scale) + 2 * MARGIN
    h = round(arena.height * scale) + 2 * MARGIN
    return w + w % 2, h + h % 2


def _scale(arena: Arena) -> float:
    return (RENDER_PIXELS - 2 * MARGIN) / max(arena.width, arena.height)


def draw(frame: Frame) -> np.ndarray:
    """The frame as uint8[H, W, 3]."""
    arena = frame.arena
    size = frame_size(arena)
    scale = _scale(arena)
    cx, cy = size[0] / 2, size[1] / 2

    def px(x: float, y: float) -> tuple[float, float]:
        return cx + x * scale, cy - y * scale

    img = Image.new("RGB", size, BACKGROUND)
    d = ImageDraw.Draw(img)
    x0, y0 = px(-arena.width / 2, arena.height / 2)
    x1, y1 = px(arena.width / 2, -arena.height / 2)
    d.rectangle((x0, y0, x1, y1), fill=FLOOR, outline=WALL, width=3)
    for ob in frame.obstacles:
        colour = OBSTACLE if ob.velocity is None else MOVING
        if isinstance(ob, Circle):
            (ax, ay), r = px(ob.x, ob.y), ob.radius * scale
            d.ellipse((ax - r, ay - r, ax + r, ay + r), fill=colour)
        elif isinstance(ob, Box | Polygon):
            d.polygon([px(x, y) for x, y in ob.vertices()], fill=colour)
        elif isinstance(ob, Segment):
            if ob.thickness > 0:
                d.polygon([px(x, y) for x, y in ob.vertices()], fill=colour)
            else:
                d.line([px(ob.x1, ob.y1), px(ob.x2, ob.y2)], fill=colour, width=3)
    (gx, gy), gr = px(*frame.goal), frame.goal_radius * scale
    d.ellipse((gx - gr, gy - gr, gx + gr, gy + gr), outline=GOAL, width=3)
    d.ellipse((gx - 3, gy - 3, gx + 3, gy + 3), fill=GOAL)
    x, y, yaw = frame.pose
    rx, ry = px(x, y)
    angles = yaw + np.asarray(frame.beam_angles, dtype=np.float64)
    ends_x = x + np.asarray(frame.ranges, dtype=np.float64) * np.cos(angles)
    ends_y = y + np.asarray(frame.ranges, dtype=np.float64) * np.sin(angles)
    for ex, ey in zip(ends_x.tolist(), ends_y.tolist(), strict=True):
        d.line([(rx, ry), px(ex, ey)], fill=RAY, width=1)
    if len(frame.path) > 1:
        d.line([px(a, b) for a, b in frame.path], fill=PATH, width=2)
    r = frame.robot_radius * scale
    d.ellipse((rx - r, ry - r, rx + r, ry + r), fill=ROBOT)
    d.line([(rx, ry), (rx + r * math.cos(yaw), ry - r * math.sin(yaw))], fill=HEADING, width=2)
    return np.asarray(img, dtype=np.uint8)


def draw_env(sim: Any, i: int, world: World, path: Sequence[tuple[float, float]]) -> np.ndarray:
    """Env i of a BatchSim (lab.sim.core) in ``world`` (its layout this episode), with the
    ``path`` it drove."""
    return draw(
        Frame(
            arena=world.arena,
            obstacles=sim.current_obstacles(i),
            pose=sim.pose(i),
            goal=sim.goal(i),
            goal_radius=float(sim.params[P_GOAL]),
            robot_radius=sim.robot.radius,
            ranges=sim.ranges[i],
            beam_angles=sim.angles,
            path=path,
        )
    )
