"""The observation spec: what each entry of a navigation observation means, versioned.

A policy is only as portable as the meaning of its inputs, so every checkpoint records the
``ObservationSpec`` it was trained with, and anything that feeds a policy (the envs, an ONNX
consumer, a robot's ROS node through :mod:`lab.sim.scan`) builds the same features from it.

Versions (``version``):

* **1** (legacy, checkpoints written before specs existed): the goal distance is divided by the
  diagonal of the *current* world's arena (5.34 m for the 4.2 × 3.3 m thesis arena) and clipped
  to 1, so the same reading means another distance in another room.
* **2** (the default): the goal distance is divided by a fixed ``goal_range`` (default
  :data:`GOAL_RANGE` = 5 m, about the thesis arena's diagonal, so the learning problem there is
  nearly unchanged) and clipped to 1: goals farther than ``goal_range`` read 1 and the bearing
  still points at them. Every feature is then independent of the arena.

Layout for n beams (both versions): ``range_i / range_max`` (i < n, ranges clipped to
[range_min, range_max]), the scaled goal distance, sin and cos of the goal bearing in the robot
frame (x ahead, y left; 0 and 1 at the goal itself), then, with ``previous_action``, the
previous action (a0, a1) as applied (clipped to [−1, 1]; 0 at reset), then, with
``previous_scan``, the previous step's n scaled ranges (the current ones again at reset). One
LiDAR frame shows where things are, two show how they move: ``previous_scan`` lets a policy
without memory tell a moving obstacle from a standing one. Like the previous action it is
state a consumer carries from one step to the next.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lab.sim.lidar import LidarSpec

OBS_VERSIONS = (1, 2)
OBS_VERSION = 2  # what new envs and new training runs use
GOAL_RANGE = 5.0  # m, version 2's default goal-distance scale
MAX_GOAL_RANGE = 1000.0


def observation_size(beams: int, previous_action: bool, previous_scan: bool) -> int:
    """Entries of an observation for ``beams`` beams (the layout in the module docstring)."""
    return beams + 3 + (2 if previous_action else 0) + (beams if previous_scan else 0)


def check_obs_settings(obs_version: Any, goal_range: Any) -> tuple[int, float]:
    """(version, goal_range) validated, or a one-line ValueError naming the argument."""
    if isinstance(obs_version, bool) or obs_version not in OBS_VERSIONS:
        raise ValueError(f"obs_version: must be one of {OBS_VERSIONS}, got {obs_version!r}")
    if (
        isinstance(goal_range, bool)
        or not isinstance(goal_range, int | float)
        or not 0.0 < goal_range <= MAX_GOAL_RANGE
    ):
        raise ValueError(f"goal_range: must be in (0, {MAX_GOAL_RANGE:g}] m, got {goal_range!r}")
    return int(obs_version), float(goal_range)


@dataclass(frozen=True)
class ObservationSpec:
    """Everything needed to turn sensor readings into a policy's observation.

    ``beam_angles`` are the robot-frame angles (rad, counter-clockwise from straight ahead) of
    the n beams in observation order; ``goal_range`` is version 2's distance scale (m) and None
    for version 1, whose scale is the current arena's diagonal (``arena_diagonal`` records the
    training world's, for reference).
    """

    version: int
    beam_angles: tuple[float, ...]
    range_min: float
    range_max: float
    goal_range: float | None
    previous_action: bool
    arena_diagonal: float | None = None
    previous_scan: bool = False

    @classmethod
    def build(
        cls,
        lidar: LidarSpec,
        obs_version: int = OBS_VERSION,
        goal_range: float = GOAL_RANGE,
        previous_action: bool = True,
        arena_diagonal: float | None = None,
        previous_scan: bool = False,
    ) -> ObservationSpec:
        """The spec of an env with this LiDAR and these observation settings (``goal_range``
        is dropped for version 1; ``arena_diagonal`` is kept for version 1 only)."""
        version, goal_range = check_obs_settings(obs_version, goal_range)
        return cls(
            version=version,
            beam_angles=tuple(float(a) for a in lidar.angles()),
            range_min=float(lidar.range_min),
            range_max=float(lidar.range_max),
            goal_range=goal_range if version >= 2 else None,
            previous_action=bool(previous_action),
            arena_diagonal=arena_diagonal if version == 1 else None,
            previous_scan=bool(previous_scan),
        )

    @property
    def beams(self) -> int:
        return len(self.beam_angles)

    @property
    def size(self) -> int:
        return observation_size(self.beams, self.previous_action, self.previous_scan)

    @property
    def goal_encoding(self) -> str:
        """One line on how the goal enters the observation."""
        scale = (
            "the current arena's diagonal"
            if self.version == 1
            else f"goal_range = {self.goal_range:g} m"
        )
        return (
            f"obs[n] = min(distance / {scale}, 1); obs[n+1], obs[n+2] = sin, cos of the goal "
            "bearing in the robot frame (x ahead, y left)"
        )

    def layout(self) -> list[str]:
        """One description per observation entry, in order."""
        n = self.beams
        names = [f"range[{i}] / {self.range_max:g} m" for i in range(n)]
        names += ["goal distance (scaled, clipped to 1)", "sin(goal bearing)", "cos(goal bearing)"]
        if self.previous_action:
            names += ["previous a0 (linear)", "previous a1 (angular)"]
        if self.previous_scan:
            names += [f"previous range[{i}] / {self.range_max:g} m" for i in range(n)]
        return names

    def to_dict(self) -> dict[str, Any]:
        """Plain data (checkpoints, ONNX metadata, JSON)."""
        data = asdict(self)
        data["beam_angles"] = [float(a) for a in self.beam_angles]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObservationSpec:
        return cls(
            version=int(data["version"]),
            beam_angles=tuple(float(a) for a in data["beam_angles"]),
            range_min=float(data["range_min"]),
            range_max=float(data["range_max"]),
            goal_range=None if data["goal_range"] is None else float(data["goal_range"]),
            previous_action=bool(data["previous_action"]),
            arena_diagonal=(
                None if data.get("arena_diagonal") is None else float(data["arena_diagonal"])
            ),
            previous_scan=bool(data.get("previous_scan", False)),  # absent before it existed
        )

    def goal_scale(self, arena_diagonal: float | None = None) -> float:
        """The divisor of the goal distance: goal_range (v2) or the arena's diagonal (v1)."""
        if self.version >= 2:
            assert self.goal_range is not None
            return self.goal_range
        diagonal = arena_diagonal if arena_diagonal is not None else self.arena_diagonal
        if diagonal is None or not diagonal > 0:
            raise ValueError("arena_diagonal: version-1 observations need the arena's diagonal")
        return float(diagonal)

    def features(
        self,
        ranges: np.ndarray,
        goal_xy: tuple[float, float],
        previous_action: tuple[float, float] = (0.0, 0.0),
        arena_diagonal: float | None = None,
        previous_ranges: np.ndarray | None = None,
    ) -> np.ndarray:
        """The observation (float32[size]) from ranges in metres (one per beam, in order; inf
        or nan for no return read as range_max), the goal in the robot frame in metres, the
        previous action and, with ``previous_scan``, the previous step's ranges (None: the
        first step of an episode, which repeats the current ones) — the same numbers the
        simulator produces."""
        r = self._scaled_ranges(ranges, "ranges")
        gx, gy = float(goal_xy[0]), float(goal_xy[1])
        d = math.hypot(gx, gy)
        out = np.empty(self.size, dtype=np.float32)
        out[: self.beams] = r
        out[self.beams] = min(d / self.goal_scale(arena_diagonal), 1.0)
        out[self.beams + 1] = gy / d if d > 0 else 0.0
        out[self.beams + 2] = gx / d if d > 0 else 1.0
        tail = self.beams + 3
        if self.previous_action:
            out[tail : tail + 2] = np.clip(np.asarray(previous_action, dtype=np.float64), -1, 1)
            tail += 2
        if self.previous_scan:
            before = (
                r
                if previous_ranges is None
                else self._scaled_ranges(previous_ranges, "previous_ranges")
            )
            out[tail:] = before
        return out

    def _scaled_ranges(self, ranges: np.ndarray, name: str) -> np.ndarray:
        """Ranges in metres as the observation holds them: no return read as range_max,
        clipped to [range_min, range_max], divided by range_max."""
        r = np.asarray(ranges, dtype=np.float64).reshape(-1)
        if r.shape[0] != self.beams:
            raise ValueError(f"{name}: expected {self.beams} beams, got {r.shape[0]}")
        r = np.where(np.isfinite(r), r, self.range_max)
        return np.clip(r, self.range_min, self.range_max) / self.range_max
