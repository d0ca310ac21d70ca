"""A plain per-env numpy implementation of one navigation env — the readable reference.

It recomputes everything with the numpy geometry of ``geometry.py`` and the closed-form
unicycle of ``robot.py``, one env at a time, with none of the kernels' shortcuts (no beam
windows, no batching). Tests check the compiled batch against it, and ``lab bench sim``
times it next to the batch so the speed-up is visible in one run. Static worlds, noise-free
LiDAR only. The geodesic distance of ``path_progress`` is the same grid and moves as
``geodesic.py`` (its tables are shared), searched with a plain heapq Dijkstra.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from lab.sim.geodesic import CELL, CROSSED, MOVE_LENGTH, MOVES, SEED_CELLS, grid_shape
from lab.sim.geometry import Geometry, cast_rays_np, clearance_np, compile_world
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
        previous_action: bool = True,
    ) -> None:
        if world.moving or lidar.noise_std > 0:
            raise ValueError("ReferenceNav: static worlds and noise-free LiDAR only")
        self.world, self.robot, self.lidar = world, robot, lidar
        self.weights = reward.vector()
        self.geodesic = reward.weights.get("path_progress", 0.0) != 0.0
        self.previous_action = previous_action
        self.dt, self.goal_radius, self.max_steps = dt, goal_radius, max_episode_steps
        self.geom = compile_world(world)
        self.angles = lidar.angles()
        self.diag = math.hypot(world.arena.width, world.arena.height)

    def reset(self, start: Pose, goal: Point) -> np.ndarray:
        self.x, self.y, self.yaw = start.x, start.y, start.yaw
        self.goal = goal
        self.d_prev = math.hypot(goal.x - start.x, goal.y - start.y)
        if self.geodesic:
            self.field = geodesic_field(self.geom, (goal.x, goal.y), self.robot.radius)
            self.dpath_prev = field_lookup(self.field, self.x, self.y, (goal.x, goal.y))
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
            *(self.prev if self.previous_action else ()),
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
        goal = (self.goal.x, self.goal.y)
        dpath = field_lookup(self.field, self.x, self.y, goal) if self.geodesic else 0.0
        terms = dict.fromkeys(TERM_NAMES, 0.0)
        outcome = None
        if collided:
            terms["collision"], outcome = 1.0, "collision"
        elif d < self.goal_radius:
            terms["goal"], outcome = 1.0, "goal"
        else:
            terms.update(
                progress=self.d_prev - d,
                path_progress=self.dpath_prev - dpath if self.geodesic else 0.0,
                time=1.0,
                proximity=max(0.0, 1.0 - nearest),
                angular=abs(w) / self.robot.w_max,
                forward=v / self.robot.v_max,
            )
            if self.max_steps is not None and self.steps >= self.max_steps:
                outcome = "timeout"
        self.d_prev, self.dpath_prev = d, dpath
        reward = float(np.dot(self.weights, [terms[n] for n in TERM_NAMES]))
        info = {
            "ranges": ranges,
            "pose": (self.x, self.y, self.yaw),
            "reward_terms": terms,
            "path_length": self.path_length,
            "distance_to_goal": d,
        }
        return obs, reward, outcome, info


def geodesic_field(geom: Geometry, goal: tuple[float, float], radius: float) -> np.ndarray:
    """D at every cell centre [ny, nx] (inf: blocked or unreachable), by Dijkstra from the
    free cells near the goal over ``MOVES`` whose ``CROSSED`` cells are all free."""
    nx, ny = grid_shape(*geom.half)
    xs = (np.arange(nx) - 0.5 * (nx - 1)) * CELL
    ys = (np.arange(ny) - 0.5 * (ny - 1)) * CELL
    cx, cy = np.meshgrid(xs, ys)
    free = (clearance_np(geom, np.stack([cx.ravel(), cy.ravel()], axis=1)) > radius).reshape(ny, nx)
    seed = np.hypot(cx - goal[0], cy - goal[1])
    field = np.where(free & (seed <= SEED_CELLS * CELL), seed, np.inf)
    rows, cols = np.nonzero(np.isfinite(field))
    heap = [(float(field[j, i]), j, i) for j, i in zip(rows.tolist(), cols.tolist(), strict=True)]
    heapq.heapify(heap)
    moves = list(zip(MOVES.tolist(), MOVE_LENGTH.tolist(), CROSSED.tolist(), strict=True))
    while heap:
        du, uj, ui = heapq.heappop(heap)
        if du > field[uj, ui]:
            continue
        for (di, dj), length, crossed in moves:
            vi, vj = ui + di, uj + dj
            if not (0 <= vi < nx and 0 <= vj < ny and free[vj, vi]):
                continue
            if not all(free[uj + b, ui + a] for a, b in crossed):
                continue
            if du + length < field[vj, vi]:
                field[vj, vi] = du + length
                heapq.heappush(heap, (du + length, vj, vi))
    return field


def field_lookup(field: np.ndarray, x: float, y: float, goal: tuple[float, float]) -> float:
    """D at (x, y): bilinear over the reachable corners of its cell, else the best
    D(c) + |p − c| over reachable cells within two cells, else the Euclidean distance."""
    ny, nx = field.shape
    fx, fy = x / CELL + 0.5 * (nx - 1), y / CELL + 0.5 * (ny - 1)
    i0, j0 = min(max(math.floor(fx), 0), nx - 2), min(max(math.floor(fy), 0), ny - 2)
    tx, ty = min(max(fx - i0, 0.0), 1.0), min(max(fy - j0, 0.0), 1.0)
    corners = field[j0 : j0 + 2, i0 : i0 + 2]
    w = np.outer([1.0 - ty, ty], [1.0 - tx, tx])
    ok = np.isfinite(corners)
    if (w * ok).sum() > 0.0:
        return float((w * np.where(ok, corners, 0.0)).sum() / (w * ok).sum())
    near = field[max(j0 - 2, 0) : j0 + 4, max(i0 - 2, 0) : i0 + 4]
    jj, ii = np.mgrid[max(j0 - 2, 0) : min(j0 + 4, ny), max(i0 - 2, 0) : min(i0 + 4, nx)]
    via = near + np.hypot((ii - 0.5 * (nx - 1)) * CELL - x, (jj - 0.5 * (ny - 1)) * CELL - y)
    if np.isfinite(via).any():
        return float(via[np.isfinite(via)].min())
    return math.hypot(goal[0] - x, goal[1] - y)
