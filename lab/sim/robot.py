"""Robot presets and the action mapping of a differential-drive robot (the exact unicycle arc
it drives is integrated in ``batch_kernels.step_batch``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """Velocity limits (m/s, rad/s) and the circular footprint radius (m) of a robot."""

    v_max: float
    w_max: float
    radius: float
    v_min: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_max", "w_max", "radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"robot.{name}: must be > 0, got {getattr(self, name)}")
        if not -self.v_max <= self.v_min < self.v_max:
            raise ValueError(
                f"robot.v_min: must be in [-v_max, v_max) = [{-self.v_max:g}, "
                f"{self.v_max:g}), got {self.v_min}"
            )

    def with_reverse(self) -> RobotSpec:
        """The same robot allowed to drive backwards at full speed."""
        return RobotSpec(self.v_max, self.w_max, self.radius, v_min=-self.v_max)

    def velocities(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map actions in [-1, 1]² (clipped) to (v, ω): a0 spans [v_min, v_max], a1 ±w_max."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        v = self.v_min + (a[..., 0] + 1.0) * 0.5 * (self.v_max - self.v_min)
        return v, a[..., 1] * self.w_max

    def actions(self, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The inverse of ``velocities``: commands (v m/s, ω rad/s) as actions in [-1, 1]²
        (clipped), e.g. a robot's last command as the policy's previous action."""
        a0 = 2.0 * (np.asarray(v, dtype=np.float64) - self.v_min) / (self.v_max - self.v_min) - 1
        a1 = np.asarray(w, dtype=np.float64) / self.w_max
        return np.clip(np.stack([a0, a1], axis=-1), -1.0, 1.0)


ROBOTS: dict[str, RobotSpec] = {
    "burger": RobotSpec(v_max=0.22, w_max=2.84, radius=0.105),
    "waffle_pi": RobotSpec(v_max=0.26, w_max=1.82, radius=0.19),
}


def resolve_robot(robot: str | RobotSpec, allow_reverse: bool) -> RobotSpec:
    """A RobotSpec from a preset name or a spec; ``allow_reverse`` lets v go to −v_max."""
    if isinstance(robot, str):
        if robot not in ROBOTS:
            raise ValueError(f"robot: must be one of {sorted(ROBOTS)}, got {robot!r}")
        robot = ROBOTS[robot]
    if not isinstance(robot, RobotSpec):
        raise ValueError(f"robot: must be a preset name or RobotSpec, got {robot!r}")
    return robot.with_reverse() if allow_reverse else robot
