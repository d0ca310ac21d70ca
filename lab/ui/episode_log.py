"""`EpisodeLog`: what the episode on screen did, step by step (for the inspector and its GIF).

It listens to the `Player` (``Player.watch``) and keeps, per step, the pose, the linear and
angular velocity the action commanded (v, ω: the action mapped through the robot's limits, as
lab.sim applies it), the reward, each reward term weighted as the reward counts it, the return so
far and the LiDAR ranges — and the obstacles where they are: a snapshot at the episode's start,
a new one whenever the world is edited mid-episode, and every step in a world with moving
obstacles. When an episode ends it becomes `EpisodeLog.last`, which "Download" renders.

The listener runs in the playback thread under the player's lock, so it only appends.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lab.sim import RewardSpec
from lab.ui.playback import Player


@dataclass
class Episode:
    """One episode's record; arrays grow per step (index 0: the reset)."""

    goal: tuple[float, float]
    goal_radius: float
    robot_radius: float
    beam_angles: np.ndarray
    range_max: float
    dt: float
    weights: dict[str, float]
    arena: dict[str, Any]
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    ranges: list[np.ndarray] = field(default_factory=list)
    v: list[float] = field(default_factory=list)  # per step (index k: step k + 1)
    w: list[float] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terms: dict[str, list[float]] = field(default_factory=dict)
    #: (first step index, obstacle dicts): the obstacles from that step on
    obstacles: list[tuple[int, list[dict[str, Any]]]] = field(default_factory=list)
    outcome: str | None = None

    @property
    def steps(self) -> int:
        return len(self.rewards)

    def times(self) -> np.ndarray:
        """Seconds at the end of each step."""
        return (np.arange(self.steps) + 1) * self.dt

    def returns(self) -> np.ndarray:
        """The return so far after each step."""
        return np.cumsum(self.rewards)

    def obstacles_at(self, k: int) -> list[dict[str, Any]]:
        """The obstacles as they were at frame ``k`` (0: the reset)."""
        current: list[dict[str, Any]] = []
        for first, obstacles in self.obstacles:
            if first > k:
                break
            current = obstacles
        return current


class EpisodeLog:
    """Records the player's episodes; ``current`` is on screen, ``last`` the last finished."""

    def __init__(self, player: Player) -> None:
        self._player = player
        self._lock = threading.Lock()
        self.current: Episode | None = None
        self.last: Episode | None = None
        self.version = 0  # bumped at every step: the inspector redraws when it changed
        self._world: Any = None
        player.watch(self._on_step)

    def _on_step(self, action: np.ndarray | None, reward: float, info: dict[str, Any]) -> None:
        env = self._player.env.unwrapped
        with self._lock:
            if action is None:
                self._begin(env, info)
            else:
                self._step(env, action, reward, info)
            self.version += 1

    def _begin(self, env: Any, info: dict[str, Any]) -> None:
        spec = env.nav_spec
        weights = RewardSpec.from_config(spec.reward).weights
        gx, gy = env.goal
        ep = Episode(
            goal=(float(gx), float(gy)),
            goal_radius=float(spec.goal_radius),
            robot_radius=float(env.robot.radius),
            beam_angles=np.asarray(env.beam_angles, dtype=np.float64),
            range_max=spec.range_limits[1],
            dt=float(spec.dt),
            weights={k: float(v) for k, v in weights.items() if v != 0.0},
            arena=env.world.arena.to_dict(),
        )
        ep.terms = {name: [] for name in ep.weights}
        ep.poses.append(tuple(float(p) for p in info["pose"]))
        ep.ranges.append(np.asarray(info["ranges"], dtype=np.float32).copy())
        self._world = env.world
        ep.obstacles.append((0, [ob.to_dict() for ob in env.current_obstacles()]))
        self.current = ep

    def _step(self, env: Any, action: np.ndarray, reward: float, info: dict[str, Any]) -> None:
        ep = self.current
        if ep is None:
            return
        robot = env.robot
        a0, a1 = (min(max(float(a), -1.0), 1.0) for a in np.asarray(action).reshape(-1)[:2])
        ep.v.append(robot.v_min + (a0 + 1.0) * 0.5 * (robot.v_max - robot.v_min))
        ep.w.append(a1 * robot.w_max)
        ep.rewards.append(float(reward))
        for name, weight in ep.weights.items():
            ep.terms[name].append(weight * float(info["reward_terms"][name]))
        ep.poses.append(tuple(float(p) for p in info["pose"]))
        ep.ranges.append(np.asarray(info["ranges"], dtype=np.float32).copy())
        if env.world is not self._world or env.world.moving:
            self._world = env.world
            ep.obstacles.append((ep.steps, [ob.to_dict() for ob in env.current_obstacles()]))
        outcome = info.get("outcome")
        if outcome is not None:
            ep.outcome = outcome
            self.last = ep

    def snapshot(self) -> tuple[Episode | None, int]:
        """(a copy of the current episode, version): its lists stop growing, for drawing."""
        with self._lock:
            ep = self.current
            if ep is None:
                return None, self.version
            copy = dataclasses.replace(
                ep,
                poses=list(ep.poses),
                ranges=list(ep.ranges),
                v=list(ep.v),
                w=list(ep.w),
                rewards=list(ep.rewards),
                terms={k: list(v) for k, v in ep.terms.items()},
                obstacles=list(ep.obstacles),
            )
            return copy, self.version
