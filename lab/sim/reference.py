"""A plain per-env numpy implementation of one navigation env — the readable reference.

It recomputes everything with the numpy geometry of ``geometry.py`` and the closed-form
unicycle of ``robot.py``, one env at a time, with none of the kernels' shortcuts (no beam
windows, no batching). Tests check the compiled batch against it, and ``lab bench sim``
times it next to the batch so the speed-up is visible in one run. Static worlds, noise-free
LiDAR only.
"""

from __future__ import annotations

import math

import numpy as np

from lab.sim.geometry import cast_rays_np, clearance_np, compile_world
from lab.sim.lidar import LidarSpec
from lab.sim.rewards import TERM_NAMES, RewardSpec
from lab.sim.robot import RobotSpec, unicycle
from lab.sim.shapes import Point, Pose
from lab.sim.world import World


class ReferenceNav:
    """One env: ``reset(start, goal)`` then ``step(action)`` → (obs, reward, outcome, info)."""

    def __init__(
        self,
        world: World,
        robot: RobotSpec,
        lidar: LidarSpec,
        reward: RewardSpec,
        dt: float = 0.1,
        goal_radius: float = 0.3,
        max_episode_steps: int | None = 500,
    ) -> None:
        if world.moving or lidar.noise_std > 0:
            raise ValueError("ReferenceNav: static worlds and noise-free LiDAR only")
        self.world, self.robot, self.lidar = world, robot, lidar
        self.weights = reward.vector()
        self.dt, self.goal_radius, self.max_steps = dt, goal_radius, max_episode_steps
        self.geom = compile_world(world)
        self.angles = lidar.angles()
        self.diag = math.hypot(world.arena.width, world.arena.height)

    def reset(self, start: Pose, goal: Point) -> np.ndarray:
        self.x, self.y, self.yaw = start.x, start.y, start.yaw
        self.goal = goal
        self.d_prev = math.hypot(goal.x - start.x, goal.y - start.y)
        self.prev = (0.0, 0.0)
        self.steps, self.path_length = 0, 0.0
        return self._observe()[0]

    def _clear(self, x: float, y: float) -> float:
        return float(clearance_np(self.geom, np.array([[x, y]]))[0])

    def _observe(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(observation, ranges in m, noise-free nearest range)."""
        lidar = self.lidar
        t = cast_rays_np(self.geom, self.x, self.y, self.yaw, self.angles, lidar.range_max)
        ranges = np.clip(t, lidar.range_min, lidar.range_max)
        gx, gy = self.goal.x - self.x, self.goal.y - self.y
        d = math.hypot(gx, gy)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        tail = [
            min(d / self.diag, 1.0),
            (-s * gx + c * gy) / d if d > 0 else 0.0,
            (c * gx + s * gy) / d if d > 0 else 1.0,
            *self.prev,
        ]
        obs = np.concatenate([ranges / lidar.range_max, tail]).astype(np.float32)
        return obs, ranges.astype(np.float32), float(t.min())

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, str | None, dict]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        v, w = self.robot.velocities(a)
        v, w = float(v), float(w)
        r = self.robot.radius
        n_sub = max(1, math.ceil(abs(v) * self.dt / (0.5 * r)))
        x0, y0, yaw0 = self.x, self.y, self.yaw
        collided = False
        for k in range(1, n_sub + 1):
            h = self.dt * k / n_sub
            self.x, self.y, self.yaw = unicycle(x0, y0, yaw0, v, w, h)
            travelled = abs(v) * h
            if k < n_sub and self._clear(self.x, self.y) <= r:
                collided = True
                break
        self.path_length += travelled
        self.steps += 1
        self.prev = (float(a[0]), float(a[1]))
        obs, ranges, nearest = self._observe()
        collided = collided or self._clear(self.x, self.y) <= r
        d = math.hypot(self.goal.x - self.x, self.goal.y - self.y)
        terms = dict.fromkeys(TERM_NAMES, 0.0)
        outcome = None
        if collided:
            terms["collision"], outcome = 1.0, "collision"
        elif d < self.goal_radius:
            terms["goal"], outcome = 1.0, "goal"
        else:
            terms.update(
                progress=self.d_prev - d,
                time=1.0,
                proximity=max(0.0, 1.0 - nearest),
                angular=abs(w) / self.robot.w_max,
                forward=v / self.robot.v_max,
            )
            if self.max_steps is not None and self.steps >= self.max_steps:
                outcome = "timeout"
        self.d_prev = d
        reward = float(np.dot(self.weights, [terms[n] for n in TERM_NAMES]))
        info = {
            "ranges": ranges,
            "pose": (self.x, self.y, self.yaw),
            "reward_terms": terms,
            "path_length": self.path_length,
            "distance_to_goal": d,
        }
        return obs, reward, outcome, info
