"""The batch simulator both envs share: arrays for B robots in B worlds, one kernel call a step.

``NavEnv`` is a batch of one and ``NavVecEnv`` a batch of B, so a vector env and B single
envs run the very same code and agree to the last bit given the same seeds. Each env keeps
its own RNG (start/goal sampling, procedural layouts, LiDAR noise, speed error), seeded as
Gymnasium seeds sub-envs.

Speed error (``speed_error`` = e, an evaluation perturbation, 0 by default): every step each
env drives its commanded v and ω multiplied by two independent factors drawn uniformly from
[1 − e, 1 + e] (drawn after that step's LiDAR noise, from the env's RNG), as wheels that slip
or a misjudged wheel radius would; the observation's previous action stays the command.

Randomised perturbations (``randomize_perturbations``, for training robust policies): each
episode draws its own LiDAR noise σ uniformly from [0, noise_std] and its speed error from
[0, speed_error] (after its start and goal, from the env's RNG); off, every episode has the
configured values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from lab.sim.batch_arrays import Outputs, Scene, Setup
from lab.sim.batch_kernels import observe_batch, step_batch
from lab.sim.episodes import choose_start_goal
from lab.sim.geodesic import SharedFields, field_distance
from lab.sim.geometry import Geometry, body_centre, compile_world
from lab.sim.kernels import (
    S_A0,
    S_A1,
    S_DPATH,
    S_DPREV,
    S_GX,
    S_GY,
    S_PATH,
    S_STEPS,
    S_X,
    S_Y,
    S_YAW,
    STATE_COLS,
    T_PATH,
    wrap,
)
from lab.sim.lidar import LidarSpec
from lab.sim.observation import (
    GOAL_RANGE,
    OBS_VERSION,
    ObservationSpec,
    check_obs_settings,
    observation_size,
)
from lab.sim.planning import shortest_path_length
from lab.sim.rewards import TERM_NAMES, RewardSpec
from lab.sim.robot import RobotSpec
from lab.sim.shapes import Obstacle, Point, Pose, WorldError, translated
from lab.sim.sim_settings import (
    check_episode_settings,
    check_flags,
    check_speed_error,
    kernel_params,
)
from lab.sim.world import World

OUTCOMES = (None, "goal", "collision", "timeout")
_LAYOUT_TRIES = 20


class BatchSim:
    """State and geometry of B envs; ``reset_envs`` starts episodes, ``step`` advances all.

    With a non-zero ``path_progress`` weight each env also holds a geodesic distance field to
    its goal (``geodesic.py``), rebuilt when its layout or goal changes (a reset with a new
    goal or procedural layout, ``set_world``); without one no field is ever built.
    """

    def __init__(
        self,
        num_envs: int,
        robot: RobotSpec,
        lidar: LidarSpec,
        reward: RewardSpec,
        dt: float,
        goal_radius: float,
        max_episode_steps: int | None,
        shortest_path: bool = True,
        previous_action: bool = True,
        obs_version: int = OBS_VERSION,
        goal_range: float = GOAL_RANGE,
        speed_error: float = 0.0,
        randomize_perturbations: bool = False,
        previous_scan: bool = False,
    ) -> None:
        self.obs_version, self.goal_range = check_obs_settings(obs_version, goal_range)
        self.speed_error = check_speed_error(speed_error)
        check_flags(
            randomize_perturbations=randomize_perturbations,
            previous_action=previous_action,
            previous_scan=previous_scan,
        )
        check_episode_settings(dt, goal_radius, max_episode_steps)
        self.randomize_perturbations = randomize_perturbations
        self.num_envs, self.robot, self.lidar, self.reward = num_envs, robot, lidar, reward
        self.shortest_path, self.previous_action = shortest_path, previous_action
        self.previous_scan = previous_scan
        n = lidar.beams
        goal_scale = self.goal_range if self.obs_version >= 2 else 0.0
        self.params = kernel_params(robot, lidar, dt, goal_radius, max_episode_steps, goal_scale)
        self.weights = reward.vector()
        self.geodesic = bool(self.weights[T_PATH] != 0.0)
        self.angles = lidar.angles()
        self.cos_a, self.sin_a = np.cos(self.angles), np.sin(self.angles)
        self.state = np.zeros((num_envs, STATE_COLS))
        self.noise = np.zeros((num_envs, n))
        self.noise_std = np.full(num_envs, lidar.noise_std)  # this episode's σ of each env
        self.episode_speed_error = np.full(num_envs, self.speed_error)  # and its speed error
        self.speed = np.ones((num_envs, 2))
        self.scratch = np.zeros((3, n))
        self.ranges = np.zeros((num_envs, n), dtype=np.float32)
        # the kernels write one frame's observation into `frame`; with previous_scan, `obs`
        # is that frame followed by the previous step's scaled ranges (_stack_scans)
        self.frame = np.zeros((num_envs, observation_size(n, previous_action, False)), np.float32)
        self.obs = (
            np.zeros((num_envs, observation_size(n, previous_action, True)), dtype=np.float32)
            if previous_scan
            else self.frame
        )
        self.terms = np.zeros((num_envs, len(TERM_NAMES)))
        self.rewards = np.zeros(num_envs)
        self.outcomes = np.zeros(num_envs, dtype=np.int8)
        self.shortest = np.full(num_envs, math.nan)
        self.counts = np.zeros((num_envs, 4), dtype=np.int64)
        self.arena = np.ones((num_envs, 2))
        self.field = np.full((num_envs, 1, 1), math.inf)  # grown when the first field is built
        self.grid = np.zeros((num_envs, 2), dtype=np.int64)  # each env's field (nx, ny)
        self._field_keys: list[tuple[Geometry, tuple[float, float]] | None] = [None] * num_envs
        self._free: list[tuple[Geometry, np.ndarray] | None] = [None] * num_envs  # per layout
        self.shared = SharedFields()  # a stress map's 2 000 resets to one goal build one field
        self._alloc((1, 1, 1, 1))
        self.worlds: list[World | None] = [None] * num_envs  # the world each env was given
        self.episode_worlds: list[World | None] = [None] * num_envs  # this episode's layout
        self._cache: dict[tuple[int, ...], tuple[World, Geometry, Geometry]] = {}

    def observation_spec(self) -> ObservationSpec:
        """The spec of this batch's observations (version 1 records env 0's arena diagonal)."""
        world = self.worlds[0]
        diagonal = math.hypot(world.arena.width, world.arena.height) if world else None
        return ObservationSpec.build(
            self.lidar,
            self.obs_version,
            self.goal_range,
            self.previous_action,
            diagonal,
            self.previous_scan,
        )

    def scene(self) -> Scene:
        """The obstacle and field arrays as the kernels take them (current allocations)."""
        return Scene(
            self.circles,
            self.boxes,
            self.segs,
            self.seg_poly,
            self.circ_body,
            self.box_body,
            self.seg_body,
            self.bodies,
            self.counts,
            self.arena,
            self.field,
            self.grid,
        )

    def setup(self) -> Setup:
        """The shared parameters, this step's noise and the workspace, as the kernels take them."""
        return Setup(
            self.params, self.weights, self.cos_a, self.sin_a, self.noise, self.speed, self.scratch
        )

    def outputs(self) -> Outputs:
        """The arrays the kernels write."""
        return Outputs(self.ranges, self.frame, self.terms, self.rewards, self.outcomes)

    def _alloc(self, cap: tuple[int, int, int, int]) -> None:
        """(Re)allocate the padded geometry arrays for capacities (C, O, S, M), keeping rows."""
        b = self.num_envs
        new = {
            "circles": np.zeros((b, cap[0], 3)),
            "boxes": np.zeros((b, cap[1], 6)),
            "segs": np.zeros((b, cap[2], 4)),
            "seg_poly": np.full((b, cap[2]), -1),
            "circ_body": np.full((b, cap[0]), -1),
            "box_body": np.full((b, cap[1]), -1),
            "seg_body": np.full((b, cap[2]), -1),
            "bodies": np.zeros((b, cap[3], 7)),
        }
        for name, arr in new.items():
            old = getattr(self, name, None)
            if old is not None:
                arr[:, : old.shape[1]] = old
            setattr(self, name, arr)
        self.capacity = cap

    def _compiled(self, world: World) -> tuple[Geometry, Geometry]:
        """(all obstacles, static obstacles) of ``world``, compiled once per layout; a layout
        is identified by the world, arena and obstacle objects (shapes are immutable)."""
        key = (id(world), id(world.arena), *map(id, world.obstacles))
        hit = self._cache.get(key)
        if hit is None or hit[0] is not world:
            if len(self._cache) >= 4 * self.num_envs + 16:
                self._cache.clear()
            hit = (world, compile_world(world), compile_world(world, static_only=True))
            self._cache[key] = hit
        return hit[1], hit[2]

    def load_world(self, i: int, world: World) -> None:
        """Put ``world``'s obstacles into env i's arrays (the robot stays where it is)."""
        if world is self.episode_worlds[i] and not world.moving:
            return  # already there, and nothing in it has moved
        g = self._compiled(world)[0]
        need = (len(g.circles), len(g.boxes), len(g.segs), len(g.bodies))
        if any(n > c for n, c in zip(need, self.capacity, strict=True)):
            self._alloc(tuple(max(n, c) for n, c in zip(need, self.capacity, strict=True)))
        nc, nb, ns, nm = need
        self.circles[i, :nc], self.boxes[i, :nb], self.segs[i, :ns] = g.circles, g.boxes, g.segs
        self.seg_poly[i, :ns], self.seg_body[i, :ns] = g.seg_poly, g.seg_body
        self.circ_body[i, :nc], self.box_body[i, :nb] = g.circ_body, g.box_body
        self.bodies[i, :nm] = g.bodies
        self.counts[i] = need
        self.arena[i] = g.half
        self.episode_worlds[i] = world

    def reset_envs(
        self,
        idx: list[int],
        rngs: list[np.random.Generator],
        options: Mapping[str, Any] | list[Mapping[str, Any]],
    ) -> None:
        """Start new episodes in envs ``idx`` (each drawing from its own RNG) and observe;
        ``options`` is one mapping for all of them or a list, one per entry of ``idx``."""
        each = options if isinstance(options, list) else [options] * len(idx)
        for i, rng, opts in zip(idx, rngs, each, strict=True):
            self._begin(i, rng, opts)
        self._draw_noise(idx, rngs)
        rows = np.asarray(idx, dtype=np.int64)
        observe_batch(rows, self.state, self.scene(), self.setup(), self.outputs())
        self._stack_scans(rows, first=True)

    def _stack_scans(self, rows: np.ndarray, first: bool) -> None:
        """With previous_scan: obs[rows] = this frame, then the previous step's scaled ranges
        (read from obs before it is overwritten; the frame's own at an episode's first step)."""
        if not self.previous_scan or rows.size == 0:
            return
        n, width = self.lidar.beams, self.frame.shape[1]
        before = self.frame[rows, :n] if first else self.obs[rows, :n]
        self.obs[rows, width:] = before
        self.obs[rows, :width] = self.frame[rows]

    def _begin(self, i: int, rng: np.random.Generator, options: Mapping[str, Any]) -> None:
        """Env i's world (procedural ones regenerated), start, goal and shortest path."""
        if options.get("world") is not None:
            self.worlds[i] = World.resolve(options["world"])
        world = self.worlds[i]
        if world is None:
            raise WorldError("world: no world given")
        radius = self.robot.radius
        for attempt in range(_LAYOUT_TRIES if world.procedural else 1):
            episode_world = world.regenerate(rng) if world.procedural else world
            static = self._compiled(episode_world)[1]

            def planner(s: Pose, g: Point, static: Geometry = static) -> float:
                return shortest_path_length(static, s, g, radius)

            try:
                start, goal, length = choose_start_goal(
                    episode_world,
                    self._compiled(episode_world)[0],
                    rng,
                    radius,
                    options,
                    planner if self.shortest_path else None,
                )
                break
            except WorldError:  # a fresh layout may block a fixed start or goal: redraw it
                if attempt == _LAYOUT_TRIES - 1 or not world.procedural:
                    raise
        self.load_world(i, episode_world)
        row = self.state[i]
        row[:] = 0.0
        row[:3] = start.x, start.y, wrap(start.yaw)
        row[S_GX], row[S_GY] = goal.x, goal.y
        row[S_DPREV] = math.hypot(goal.x - start.x, goal.y - start.y)
        self.shortest[i] = length
        if self.randomize_perturbations:
            self.noise_std[i] = rng.uniform(0.0, self.lidar.noise_std)
            self.episode_speed_error[i] = rng.uniform(0.0, self.speed_error)
        if self.geodesic:
            self._update_field(i)

    def _update_field(self, i: int) -> None:
        """Env i's geodesic field for its layout and goal (kept while both are unchanged) and
        D at the robot as D_{t−1}, so path_progress pays only for moves after this call."""
        world = self.episode_worlds[i]
        assert world is not None
        static = self._compiled(world)[1]
        goal = self.goal(i)
        if self._free[i] is None or self._free[i][0] is not static:
            self._free[i] = (static, self.shared.mask(static, self.robot.radius))
        free = self._free[i][1]
        ny, nx = free.shape
        key = self._field_keys[i]
        if key is None or key[0] is not static or key[1] != goal:
            _, cy, cx = self.field.shape
            if ny > cy or nx > cx:
                grown = np.full((self.num_envs, max(ny, cy), max(nx, cx)), math.inf)
                grown[:, :cy, :cx] = self.field
                self.field = grown
            self.shared.fill(static, free, goal, self.field[i, :ny, :nx])
            self.grid[i] = nx, ny
            self._field_keys[i] = (static, goal)
        x, y, _ = self.pose(i)
        self.state[i, S_DPATH] = field_distance(self.field[i], nx, ny, x, y, goal[0], goal[1])

    def _draw_noise(self, idx: Any, rngs: Any) -> None:
        if self.lidar.noise_std > 0:
            for i, rng in zip(idx, rngs, strict=True):
                self.noise[i] = rng.normal(0.0, self.noise_std[i], self.lidar.beams)

    def step(
        self, actions: np.ndarray, active: np.ndarray, rngs: list[np.random.Generator]
    ) -> None:
        """Advance every env with ``active[i]``; results land in obs/rewards/terms/outcomes."""
        if self.lidar.noise_std > 0:
            idx = np.flatnonzero(active)
            self._draw_noise(idx, [rngs[i] for i in idx])
        if self.speed_error > 0:
            for i in np.flatnonzero(active):
                e = self.episode_speed_error[i]
                self.speed[i] = rngs[i].uniform(1.0 - e, 1.0 + e, 2)
        step_batch(active, actions, self.state, self.scene(), self.setup(), self.outputs())
        self._stack_scans(np.flatnonzero(active), first=False)

    def set_world(self, i: int, world: World) -> None:
        """Replace env i's world mid-episode, keeping the robot and goal where they are (and
        rebuilding its geodesic field, if any, from the robot's position on)."""
        self.worlds[i] = world
        self.load_world(i, world)
        if self.geodesic:
            self._update_field(i)

    def current_obstacles(self, i: int) -> list[Obstacle]:
        """Env i's obstacles where they are now (moving ones displaced and re-aimed)."""
        world = self.episode_worlds[i]
        if world is None:
            return []
        out, m = [], 0
        for ob in world.obstacles:
            if ob.velocity is None:
                out.append(ob)
                continue
            body = self.bodies[i, m]
            cx, cy = body_centre(ob)
            out.append(translated(ob, body[0] - cx, body[1] - cy, (body[2], body[3])))
            m += 1
        return out

    def pose(self, i: int) -> tuple[float, float, float]:
        return float(self.state[i, S_X]), float(self.state[i, S_Y]), float(self.state[i, S_YAW])

    def goal(self, i: int) -> tuple[float, float]:
        return float(self.state[i, S_GX]), float(self.state[i, S_GY])

    def path_length(self, i: int) -> float:
        return float(self.state[i, S_PATH])

    def steps(self, i: int) -> int:
        return int(self.state[i, S_STEPS])

    def previous_action(self, i: int) -> tuple[float, float]:
        return float(self.state[i, S_A0]), float(self.state[i, S_A1])

    def distance_to_goal(self, i: int) -> float:
        return float(self.state[i, S_DPREV])

    def path_distance_to_goal(self, i: int) -> float:
        """D, the geodesic goal distance (0 unless path_progress weighs)."""
        return float(self.state[i, S_DPATH])
