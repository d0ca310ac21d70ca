"""The robot's trail: the path of the episode on screen, drawn in short pieces.

A trail of a few hundred points re-sent whole at every frame was the costliest message of a
playback frame (a page rebuilds the geometry of every segment it is sent). So the trail is a
chain of line-segment nodes of at most `CHUNK` segments each: a new point re-sends only the
newest piece; a full piece stays as it is and a new one starts where it ended. The trail
fades with age piece by piece (the oldest palest), recoloured only when a piece is added, and
keeps about `MAX_POINTS` points: the oldest piece goes when the trail grows past them.
"""

from __future__ import annotations

import math

import numpy as np
import viser

TRAIL_NEW = np.array([30, 90, 230], dtype=np.float32)
TRAIL_OLD = np.array([215, 225, 245], dtype=np.float32)
MAX_POINTS = 400
CHUNK = 32  # segments per piece
MIN_STEP_M = 0.01  # closer points add nothing to see
HEIGHT = 0.01
THICKNESS = 0.02


def piece_colors(pieces: int) -> np.ndarray:
    """One colour [pieces, 3] per piece, oldest first: pale to strong."""
    t = np.linspace(0.0, 1.0, pieces, dtype=np.float32) if pieces > 1 else np.ones(1)
    return (TRAIL_OLD[None, :] * (1 - t[:, None]) + TRAIL_NEW[None, :] * t[:, None]).astype(
        np.uint8
    )


class Trail:
    """The trail's nodes under ``/world/trail/<k>`` in a viser scene."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self._scene = scene
        self._pieces: list[list[tuple[float, float]]] = []  # each piece's points
        self._handles: list[viser.LineSegmentsHandle] = []
        self._names = 0  # node names are never reused within a session

    @property
    def points(self) -> list[tuple[float, float]]:
        """The trail's points, oldest first (a piece's first point is its previous' last)."""
        out: list[tuple[float, float]] = []
        for piece in self._pieces:
            out.extend(piece[1:] if out else piece)
        return out

    @property
    def handles(self) -> list[viser.LineSegmentsHandle]:
        """The pieces' scene nodes, oldest first (tests read what the page was sent)."""
        return list(self._handles)

    def reset(self, start: tuple[float, float] | None = None) -> None:
        """Clear the trail (a new episode), optionally starting it at ``start``."""
        for handle in self._handles:
            handle.remove()
        self._handles = []
        self._pieces = [[start]] if start is not None else []

    def add(self, x: float, y: float, send: bool = True) -> None:
        """Extend the trail to (x, y); ``send`` False keeps the point for the next send (a
        frame the pacer skipped, lab/ui/pacing.py)."""
        if not self._pieces:
            self._pieces = [[(x, y)]]
            return
        piece = self._pieces[-1]
        if math.dist(piece[-1], (x, y)) < MIN_STEP_M:
            return
        if len(piece) > CHUNK and len(self._handles) == len(self._pieces):
            self._pieces.append([piece[-1]])  # the full piece stays as it was sent
            piece = self._pieces[-1]
        piece.append((x, y))
        if sum(len(p) - 1 for p in self._pieces) > MAX_POINTS and len(self._pieces) > 1:
            self._pieces.pop(0)
            if self._handles:  # pieces are sent in order: the first handle was its
                self._handles.pop(0).remove()
        if send:
            self._send()

    def _send(self) -> None:
        """Send the newest piece (a new node when it has none yet, then recolour all)."""
        piece = self._pieces[-1]
        if len(piece) < 2:
            return
        colors = piece_colors(len(self._pieces))
        seg = np.zeros((len(piece) - 1, 2, 3), dtype=np.float32)
        xy = np.asarray(piece, dtype=np.float32)
        seg[:, 0, :2], seg[:, 1, :2] = xy[:-1], xy[1:]
        seg[:, :, 2] = HEIGHT
        rgb = np.broadcast_to(colors[-1], seg.shape).copy()
        if len(self._handles) < len(self._pieces):
            self._names += 1
            self._handles.append(
                self._scene.add_line_segments(
                    f"/world/trail/{self._names}", seg, rgb, thickness=THICKNESS
                )
            )
            for handle, color in zip(self._handles[:-1], colors[:-1], strict=True):
                handle.colors = np.broadcast_to(color, handle.colors.shape).copy()
        else:
            self._handles[-1].points = seg
            self._handles[-1].colors = rgb
