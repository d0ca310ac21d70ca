"""The test oracle: a plain per-env numpy implementation of one navigation env.

Not used by the envs (``NavEnv`` / ``NavVecEnv`` run the compiled kernels, the one production
implementation). It recomputes everything with numpy — the closed-form ``unicycle``, the
vectorised ray cast ``cast_rays_np``, ``geometry.clearance_np`` — one env at a time, with none
of the kernels' shortcuts (no beam windows, no batching). ``tests/sim/test_oracle.py`` and
``tests/sim/test_raycast.py`` check the compiled batch against it, and ``lab bench sim`` times
it next to the batch (as "reference") so the speed-up is visible in one run. Noise-free LiDAR
only.
The geodesic distance of ``path_progress`` is the same grid and moves as ``geodesic.py``
(its tables are shared), searched with a plain heapq Dijkstra.

Moving obstacles follow the batch's rules, written out again here: each step they move
first, one after another in world order (a later one sees the earlier ones where they
have just gone), and then the robot drives, is checked for contact and casts its LiDAR
against them where they now are. A mover is mirrored back off a wall its extents crossed;
it is blocked by any overlap of its bounding circle with the exact static shapes or with
the other movers' bounding circles — it then stays put and its velocity is reflected about
the deepest contact's normal if it was heading into it, else reversed (it slid past the
shape's nearest point) — unless the move leaves it less deep than where it was (a mover
placed in contact may leave it).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lab.sim.geodesic import CELL, CROSSED, MOVE_LENGTH, MOVES, SEED_CELLS, grid_shape
from lab.sim.geometry import (
    Geometry,
    all_segments,
    body_centre,
    body_row,
    clearance_np,
    compile_world,
)
from lab.sim.kernels import wrap
from lab.sim.lidar import LidarSpec
from lab.sim.observation import GOAL_RANGE
from lab.sim.rewards import TERM_NAMES, RewardSpec
from lab.sim.robot import RobotSpec
from lab.sim.shapes import Obstacle, Point, Pose, translated
from lab.sim.world import World


@dataclass
class Mover:
    """A moving obstacle's state: centre and velocity, and the bounding radius and half
    extents about that centre that its contacts and wall bounces use."""

    x: float
    y: float
    vx: float
    vy: float
    radius: float
    ex: float
    ey: float


def off_walls(c: float, v: float, e: float, half: float) -> tuple[float, float]:
    """(position, velocity) along one axis of a centre c moving at v whose half extent e
    crossed the wall at ±half: mirrored back inside (never past the opposite wall) and the
    velocity turned away from that wall; unchanged when it stays inside."""
    if c + e > half:
        return max(2.0 * (half - e) - c, -half + e), -abs(v)
    if c - e < -half:
        return min(2.0 * (-half + e) - c, half - e), abs(v)
    return c, v


def unicycle(
    x: float, y: float, yaw: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Pose after driving the arc of constant (v, ω) for dt seconds — the closed form.

    The chord of the arc has length v·dt·sinc(ω·dt/2) and points along the mean heading
    yaw + ω·dt/2; this equals (v/ω)(sin(yaw+ω dt) − sin yaw, cos yaw − cos(yaw+ω dt)) and
    stays exact as ω → 0.
    """
    half = 0.5 * w * dt
    chord = v * dt * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
    heading = yaw + half
    new_yaw = float(wrap(yaw + w * dt))
    return x + chord * math.cos(heading), y + chord * math.sin(heading), new_yaw


def cast_rays_np(
    geom: Geometry, x: float, y: float, yaw: float, angles: np.ndarray, range_max: float
) -> np.ndarray:
    """Distance along each beam to the first surface, capped at ``range_max``; 0 if the
    origin is inside an obstacle: what ``kernels.cast_beams`` computes, vectorised over the
    beams; float64[n]."""
    theta = yaw + np.asarray(angles, dtype=np.float64)
    dx, dy = np.cos(theta), np.sin(theta)
    hw, hh = geom.half
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (hw - x) / dx, np.where(dx < 0, (-hw - x) / dx, np.inf))
        ty = np.where(dy > 0, (hh - y) / dy, np.where(dy < 0, (-hh - y) / dy, np.inf))
    t = np.minimum(np.minimum(tx, ty), range_max)
    t = np.maximum(t, 0.0)
    if len(geom.circles):  # ray-circle by the quadratic
        mx, my = x - geom.circles[:, 0], y - geom.circles[:, 1]
        b = dx[:, None] * mx + dy[:, None] * my
        c = mx * mx + my * my - geom.circles[:, 2] ** 2
        disc = b * b - c
        hit_t = np.where(c <= 0, 0.0, -b - np.sqrt(np.maximum(disc, 0.0)))
        ok = (disc >= 0) & ((c <= 0) | (b <= 0))
        t = np.minimum(t, np.where(ok, hit_t, np.inf).min(axis=1))
    segs = all_segments(geom)
    if len(segs):  # ray-segment by 2-D cross products
        ax, ay = segs[:, 0], segs[:, 1]
        ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
        wx, wy = ax - x, ay - y
        denom = dx[:, None] * ey - dy[:, None] * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (wx * ey - wy * ex) / denom
            ss = (wx * dy[:, None] - wy * dx[:, None]) / denom
        ok = (np.abs(denom) > 1e-15) & (tt >= 0) & (ss >= -1e-12) & (ss <= 1 + 1e-12)
        t = np.minimum(t, np.where(ok, tt, np.inf).min(axis=1))
    if len(geom.boxes) or (geom.seg_poly >= 0).any():  # origins inside solids see nothing
        inside = clearance_np(geom, np.array([[x, y]]), walls=False)[0] <= 0
        if inside:
            t[:] = 0.0
    return t


class OracleNav:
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
        goal_range: float | None = GOAL_RANGE,
    ) -> None:
        """``goal_range`` None: observation version 1 (the arena's diagonal scales the goal)."""
        if lidar.noise_std > 0:
            raise ValueError("OracleNav: noise-free LiDAR only")
        self.world, self.robot, self.lidar = world, robot, lidar
        self.weights = reward.vector()
        self.geodesic = reward.weights.get("path_progress", 0.0) != 0.0
        self.previous_action = previous_action
        self.dt, self.goal_radius, self.max_steps = dt, goal_radius, max_episode_steps
        self.angles = lidar.angles()
        self.goal_scale = goal_range or math.hypot(world.arena.width, world.arena.height)
        self._place(world.obstacles)

    def _place(self, obstacles: Sequence[Obstacle]) -> None:
        """Put the world's obstacles where ``obstacles`` has them: ``geom`` holds every
        shape (what the robot meets and the LiDAR sees), ``static`` the fixed ones (what
        movers bounce off and the geodesic field goes round), ``movers`` the moving ones."""
        placed = World(self.world.arena, list(obstacles))
        self.start_obstacles = placed.obstacles
        self.geom = compile_world(placed)
        self.static = compile_world(placed, static_only=True)
        self.movers = [Mover(*body_row(ob)) for ob in placed.obstacles if ob.velocity is not None]

    def reset(
        self, start: Pose, goal: Point, obstacles: Sequence[Obstacle] | None = None
    ) -> np.ndarray:
        """Start an episode; ``obstacles`` (the world's, in its order) say where the moving
        ones start and how fast they go — by default where the world puts them."""
        self._place(self.world.obstacles if obstacles is None else obstacles)
        self.x, self.y, self.yaw = start.x, start.y, start.yaw
        self.goal = goal
        self.d_prev = math.hypot(goal.x - start.x, goal.y - start.y)
        if self.geodesic:
            self.field = geodesic_field(self.static, (goal.x, goal.y), self.robot.radius)
            self.dpath_prev = field_lookup(self.field, self.x, self.y, (goal.x, goal.y))
        self.prev = (0.0, 0.0)
        self.steps, self.path_length = 0, 0.0
        return self._observe()[0]

    def current_obstacles(self) -> list[Obstacle]:
        """The obstacles where they are now, moving ones displaced and with their velocity."""
        out, movers = [], iter(self.movers)
        for ob in self.start_obstacles:
            if ob.velocity is None:
                out.append(ob)
                continue
            m = next(movers)
            cx, cy = body_centre(ob)
            out.append(translated(ob, m.x - cx, m.y - cy, (m.vx, m.vy)))
        return out

    def _contact(self, m: int, x: float, y: float) -> tuple[float, float, float]:
        """(depth, normal x, normal y) of the deepest overlap of mover m's bounding circle
        at (x, y) with a static shape's surface or another mover's bounding circle; depth 0
        if it touches none. The normal is the unit vector from the nearest point of that
        shape's core (a disc's centre, a solid's nearest surface point) to (x, y); a centre
        on a core gives no direction and counts as no contact, as in the batch."""
        g = self.static
        cores, reach = [g.circles[:, :2]], [g.circles[:, 2]]
        if len(g.boxes):  # nearest point of each solid box: clamped in its own frame
            b, c, s = g.boxes, g.boxes[:, 2], g.boxes[:, 3]
            rx, ry = x - b[:, 0], y - b[:, 1]
            qx = np.clip(c * rx + s * ry, -b[:, 4], b[:, 4])
            qy = np.clip(-s * rx + c * ry, -b[:, 5], b[:, 5])
            cores.append(np.stack([b[:, 0] + c * qx - s * qy, b[:, 1] + s * qx + c * qy], axis=1))
            reach.append(np.zeros(len(b)))
        if len(g.segs):  # nearest point of each wall and polygon edge
            a, e = g.segs[:, :2], g.segs[:, 2:] - g.segs[:, :2]
            t = ((x - a[:, 0]) * e[:, 0] + (y - a[:, 1]) * e[:, 1]) / np.maximum(
                (e * e).sum(axis=1), 1e-300
            )
            cores.append(a + np.clip(t, 0.0, 1.0)[:, None] * e)
            reach.append(np.zeros(len(e)))
        others = [b for k, b in enumerate(self.movers) if k != m]
        cores.append(np.array([(b.x, b.y) for b in others]).reshape(-1, 2))
        reach.append(np.array([b.radius for b in others]))
        gap = np.array([x, y]) - np.concatenate(cores)
        dist = np.hypot(gap[:, 0], gap[:, 1])
        depth = np.where(dist > 0, self.movers[m].radius + np.concatenate(reach) - dist, 0.0)
        if not depth.size or depth.max() <= 0:
            return 0.0, 0.0, 0.0
        k = int(np.argmax(depth))  # the first of equally deep contacts, as in the batch
        return float(depth[k]), float(gap[k, 0] / dist[k]), float(gap[k, 1] / dist[k])

    def _move_obstacles(self) -> None:
        """Advance the movers by one period, one after another, and carry their shapes."""
        hw, hh = self.geom.half
        for m, b in enumerate(self.movers):
            ox, oy = b.x, b.y
            x, vx = off_walls(ox + b.vx * self.dt, b.vx, b.ex, hw)
            y, vy = off_walls(oy + b.vy * self.dt, b.vy, b.ey, hh)
            depth, nx, ny = self._contact(m, x, y)
            if depth > 0 and depth >= self._contact(m, ox, oy)[0]:  # blocked: bounce, stay
                dot = vx * nx + vy * ny
                if dot < 0:  # into the contact: mirror the velocity in its normal
                    vx, vy = vx - 2.0 * dot * nx, vy - 2.0 * dot * ny
                else:  # past the shape's nearest point: back the way it came
                    vx, vy = -vx, -vy
                x, y = ox, oy
            b.x, b.y, b.vx, b.vy = x, y, vx, vy
            shift = np.array([x - ox, y - oy])
            g = self.geom
            g.circles[g.circ_body == m, :2] += shift
            g.boxes[g.box_body == m, :2] += shift
            g.segs[g.seg_body == m] += np.tile(shift, 2)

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
            min(d / self.goal_scale, 1.0),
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
        if self.movers:
            self._move_obstacles()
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
