"""A real LiDAR's scan as a policy's beams: the ROS-free core of deploying a policy on a robot.

A ``sensor_msgs/LaserScan`` has its own beam count, start angle and increment (an LDS-01 on a
TurtleBot3: 360 beams from 0 rad, 1° apart; others start at −π or cover 270°). A policy reads
``spec.beams`` rays at ``spec.beam_angles`` (lab.sim.observation). ``resample_scan`` picks,
for every policy beam, the scan reading whose angle is nearest to it (wrapping round the
circle), after turning the scan's readings into what the simulator reports:

* NaN, +inf, 0 and anything below the scan's own ``range_min`` or above its ``range_max``
  mean "no return" (REP 117; the LDS-01 publishes 0 for it): the policy's ``range_max``.
* −inf means "too close to measure" (REP 117): the policy's ``range_min``.
* everything else is clipped to the policy's [range_min, range_max].

Policy beams farther than one scan increment from every scan beam (a 360° policy on a 270°
LiDAR) read ``range_max`` and are listed by ``ScanResampler.uncovered``. Nearest-beam picking,
not interpolation: averaging across an edge would invent a wall halfway between two. The
LiDAR's mounting offset from the robot's centre (a few cm on a TurtleBot3) is ignored; its yaw
in the robot frame is ``yaw_offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lab.sim.observation import ObservationSpec


@dataclass(frozen=True)
class ScanLayout:
    """The beam geometry of a LaserScan: ``count`` readings from ``angle_min`` (rad, scan
    frame) ``angle_increment`` apart, valid in [range_min, range_max] m; the scan frame is
    turned by ``yaw_offset`` rad in the robot frame (x ahead, y left)."""

    count: int
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    yaw_offset: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.count, int) or self.count < 1:
            raise ValueError(f"scan.count: must be a positive integer, got {self.count!r}")
        if not math.isfinite(self.angle_increment) or self.angle_increment == 0.0:
            raise ValueError(
                f"scan.angle_increment: must be finite and non-zero, got {self.angle_increment}"
            )
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError(
                f"scan.range_min, range_max: must satisfy 0 <= min < max, got "
                f"({self.range_min}, {self.range_max})"
            )

    def angles(self) -> np.ndarray:
        """Each reading's angle in the robot frame (rad)."""
        return self.yaw_offset + self.angle_min + self.angle_increment * np.arange(self.count)


@dataclass
class ScanResampler:
    """Maps scans of one ``layout`` onto a policy's beams (the index table is built once)."""

    spec: ObservationSpec
    layout: ScanLayout
    index: np.ndarray = field(init=False)
    uncovered: list[int] = field(init=False)

    def __post_init__(self) -> None:
        scan = self.layout.angles()
        policy = np.asarray(self.spec.beam_angles, dtype=np.float64)
        gap = np.abs(_wrap(policy[:, None] - scan[None, :]))  # [policy beams, scan beams]
        self.index = np.argmin(gap, axis=1)
        nearest = gap[np.arange(len(policy)), self.index]
        self.uncovered = np.flatnonzero(nearest > abs(self.layout.angle_increment)).tolist()

    def ranges(self, scan_ranges: np.ndarray) -> np.ndarray:
        """The policy's ranges (float64[spec.beams], metres) from one scan's readings."""
        r = np.asarray(scan_ranges, dtype=np.float64).reshape(-1)
        if r.shape[0] != self.layout.count:
            raise ValueError(
                f"scan ranges: expected {self.layout.count} readings, got {r.shape[0]}"
            )
        spec, lay = self.spec, self.layout
        close = r == -np.inf
        none = ~close & (
            np.isnan(r) | (r == np.inf) | (r <= 0.0) | (r < lay.range_min) | (r > lay.range_max)
        )
        clean = np.where(none, spec.range_max, np.where(close, spec.range_min, r))
        out = np.clip(clean[self.index], spec.range_min, spec.range_max)
        out[self.uncovered] = spec.range_max
        return out

    def observation(
        self,
        scan_ranges: np.ndarray,
        goal_xy: tuple[float, float],
        previous_action: tuple[float, float] = (0.0, 0.0),
        arena_diagonal: float | None = None,
        previous_scan_ranges: np.ndarray | None = None,
    ) -> np.ndarray:
        """The policy's observation (float32[spec.size]) from a scan, the goal in the robot
        frame (m), the previous action in [−1, 1]² and, for a spec with ``previous_scan``, the
        previous scan's ranges in this layout (None at an episode's first step)
        (``spec.features``)."""
        before = None if previous_scan_ranges is None else self.ranges(previous_scan_ranges)
        return self.spec.features(
            self.ranges(scan_ranges), goal_xy, previous_action, arena_diagonal, before
        )


def resample_scan(spec: ObservationSpec, layout: ScanLayout, scan_ranges: np.ndarray) -> np.ndarray:
    """One scan's readings as the policy's ranges (m); see ``ScanResampler`` to map many."""
    return ScanResampler(spec, layout).ranges(scan_ranges)


def goal_in_robot_frame(
    pose: tuple[float, float, float], goal: tuple[float, float]
) -> tuple[float, float]:
    """The goal (x, y in the pose's frame, e.g. odom) in the robot frame: x ahead, y left."""
    x, y, yaw = pose
    dx, dy = goal[0] - x, goal[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
