"""An `Episode` (lab/ui/episode_log.py) as an animated GIF, drawn top-down with Pillow.

Frames show the arena, the obstacles as they were at that step (edits and moving obstacles
included), the goal disc, the LiDAR rays (red near, green far), the path so far and the robot
with its heading; the last frame names the outcome and is held. Drawing straight into a
paletted image keeps a 300-step episode to well under a second, so the browser's "Download"
answers at once. ``every`` keeps every n-th step; frames play at the sim's real time × ``speed``.
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from lab.sim import obstacle_from_dict
from lab.ui.episode_log import Episode

PALETTE = {
    "floor": (246, 246, 241),
    "wall": (120, 112, 104),
    "obstacle": (120, 130, 150),
    "goal": (150, 220, 160),
    "goal_edge": (30, 150, 70),
    "path": (30, 90, 230),
    "robot": (40, 40, 48),
    "heading": (250, 250, 250),
    "text": (20, 20, 20),
    "near": (230, 40, 40),
    "mid": (220, 160, 40),
    "far": (40, 170, 80),
}
INDEX = {name: i for i, name in enumerate(PALETTE)}
HOLD_FRAMES = 10
MARGIN_PX = 10


def _palette() -> list[int]:
    flat = [c for rgb in PALETTE.values() for c in rgb]
    return flat + [0] * (768 - len(flat))


class _Frame:
    """Maps arena metres to pixels (y up) for one frame size."""

    def __init__(self, arena: dict[str, Any], size_px: int) -> None:
        self.hw, self.hh = float(arena["width"]) / 2, float(arena["height"]) / 2
        self.scale = (size_px - 2 * MARGIN_PX) / (2 * max(self.hw, self.hh))
        self.w = int(2 * self.hw * self.scale) + 2 * MARGIN_PX
        self.h = int(2 * self.hh * self.scale) + 2 * MARGIN_PX + 16  # a line for the caption

    def px(self, x: float, y: float) -> tuple[float, float]:
        return (MARGIN_PX + (x + self.hw) * self.scale, 16 + MARGIN_PX + (self.hh - y) * self.scale)


def render_gif(ep: Episode, size_px: int = 360, every: int = 1, speed: float = 1.0) -> bytes:
    """The episode as GIF bytes (raises ValueError for an episode with no step yet)."""
    if ep.steps == 0:
        raise ValueError("Download: the episode has no step yet")
    if every < 1 or not speed > 0:
        raise ValueError(f"every/speed: must be >= 1 and > 0, got {every}, {speed}")
    f = _Frame(ep.arena, size_px)
    keep = list(range(0, ep.steps + 1, every))
    if keep[-1] != ep.steps:
        keep.append(ep.steps)
    shapes: dict[int, list[Any]] = {}
    frames = []
    for k in keep:
        key = max((first for first, _ in ep.obstacles if first <= k), default=0)
        if key not in shapes:
            shapes[key] = [_outline(f, ob) for ob in ep.obstacles_at(k)]
        frames.append(_draw(ep, f, k, shapes[key]))
    duration = round(1000 * ep.dt * every / speed)
    durations = [duration] * len(frames)
    durations[-1] = duration * HOLD_FRAMES
    out = io.BytesIO()
    frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0
    )
    return out.getvalue()


def _outline(f: _Frame, ob: dict[str, Any]) -> Any:
    """A circle as its pixel bounding box (a tuple), any other shape as its pixel polygon."""
    if ob["kind"] == "circle":
        (x0, y0), (x1, y1) = (
            f.px(ob["x"] - ob["radius"], ob["y"] + ob["radius"]),
            f.px(ob["x"] + ob["radius"], ob["y"] - ob["radius"]),
        )
        return (x0, y0, x1, y1)
    return [f.px(*p) for p in obstacle_from_dict(ob, "obstacle").vertices()]


def _draw(ep: Episode, f: _Frame, k: int, obstacles: list[Any]) -> Image:
    image = Image.new("P", (f.w, f.h), INDEX["floor"])
    image.putpalette(_palette())
    d = ImageDraw.Draw(image)
    d.rectangle((*f.px(-f.hw, f.hh), *f.px(f.hw, -f.hh)), outline=INDEX["wall"], width=3)
    for poly in obstacles:
        if isinstance(poly, tuple):
            d.ellipse(poly, fill=INDEX["obstacle"])
        elif len(poly) >= 3:
            d.polygon(poly, fill=INDEX["obstacle"])
        else:
            d.line(poly, fill=INDEX["obstacle"], width=2)
    gx, gy = f.px(*ep.goal)
    r = ep.goal_radius * f.scale
    d.ellipse((gx - r, gy - r, gx + r, gy + r), fill=INDEX["goal"], outline=INDEX["goal_edge"])
    x, y, yaw = ep.poses[k]
    cx, cy = f.px(x, y)
    for angle, dist in zip(ep.beam_angles, ep.ranges[k], strict=True):
        t = float(dist) / ep.range_max
        color = INDEX["near"] if t < 0.15 else INDEX["mid"] if t < 0.4 else INDEX["far"]
        end = f.px(x + dist * math.cos(yaw + angle), y + dist * math.sin(yaw + angle))
        d.line(((cx, cy), end), fill=color, width=1)
    if k > 0:
        d.line([f.px(px, py) for px, py, _ in ep.poses[: k + 1]], fill=INDEX["path"], width=2)
    rr = max(ep.robot_radius * f.scale, 2.0)
    d.ellipse((cx - rr, cy - rr, cx + rr, cy + rr), fill=INDEX["robot"])
    d.line(
        ((cx, cy), (cx + rr * math.cos(yaw), cy - rr * math.sin(yaw))),
        fill=INDEX["heading"],
        width=2,
    )
    caption = f"t = {k * ep.dt:.1f} s   return {float(np.sum(ep.rewards[:k])):.1f}"
    if k == ep.steps and ep.outcome is not None:
        caption += f"   {ep.outcome.upper()}"
    d.text((MARGIN_PX, 3), caption, fill=INDEX["text"])
    return image
