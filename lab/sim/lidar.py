"""The 2-D LiDAR model: beam layout, range limits and noise (the casting lives in geometry)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_NOISE_STD = 1.0  # m, the range noise's largest std (the config's bound too)


@dataclass(frozen=True)
class LidarSpec:
    """``beams`` rays over ``fov`` radians, readings clipped to [range_min, range_max] metres.

    A full 360° scan has beam i at angle 2π·i/n (beam 0 straight ahead, counter-clockwise, no
    repeated endpoint). A narrower ``fov`` spreads the beams evenly over [−fov/2, fov/2],
    beam 0 at the right-hand edge, still counter-clockwise. Rays start at the robot's centre;
    Gaussian noise of std ``noise_std`` is added to readings that hit something.
    """

    beams: int = 36
    fov: float = 2.0 * math.pi
    range_min: float = 0.12
    range_max: float = 3.5
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.beams, int | np.integer) or not 1 <= self.beams <= 4096:
            raise ValueError(f"lidar_beams: must be an integer in [1, 4096], got {self.beams!r}")
        if not 0.0 < self.fov <= 2.0 * math.pi + 1e-12:
            raise ValueError(f"lidar_fov: must be in (0, 2π], got {self.fov}")
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError(
                f"lidar_range: must satisfy 0 <= min < max, got "
                f"({self.range_min}, {self.range_max})"
            )
        if isinstance(self.noise_std, bool) or not (
            isinstance(self.noise_std, int | float | np.floating)
            and 0.0 <= self.noise_std <= MAX_NOISE_STD
        ):
            raise ValueError(
                f"lidar_noise_std: must be in [0, {MAX_NOISE_STD:g}] m, got {self.noise_std!r}"
            )
        object.__setattr__(self, "noise_std", float(self.noise_std))

    @property
    def full_circle(self) -> bool:
        return self.fov >= 2.0 * math.pi - 1e-12

    @property
    def first_angle(self) -> float:
        """Angle of beam 0 in the robot frame."""
        return 0.0 if self.full_circle or self.beams == 1 else -self.fov / 2.0

    @property
    def spacing(self) -> float:
        """Angle between neighbouring beams."""
        if self.full_circle:
            return 2.0 * math.pi / self.beams
        return self.fov / (self.beams - 1) if self.beams > 1 else 0.0

    def angles(self) -> np.ndarray:
        """Beam angles in the robot frame, float64[n]."""
        return self.first_angle + self.spacing * np.arange(self.beams, dtype=np.float64)
