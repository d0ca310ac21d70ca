"""Stress maps: where in a world a policy reaches the goal, from a grid of starts or goals.

A *stress map* rolls the policy out from every collision-free cell of a grid over the arena
(``GridSpec``: nx × ny positions × a few headings) to one goal; a *goal map* rolls it out from one
start to every collision-free cell as the goal. Each cell keeps its episode's outcome (goal,
collision, timeout) and length, and the map its success rate. Nobody else offers this, and it is
what makes "drag an obstacle, see where the policy now fails" a one-second loop.

All episodes of a map run side by side in one ``NavVecEnv`` (autoreset disabled): one reset for
all starts, then one compiled sim call and one batched policy call per step, for the episodes
still running only (``step(active=...)``), so a map costs the steps its episodes take. Episode i
is reset with ``seed + i``, the same as a ``NavEnv`` reset with that seed and the same start and
goal: `rollouts` equals single-env episodes (tests/server/test_stress.py proves it).

Replays are exact: a map keeps every episode's actions, and a ``NavEnv`` stepped with them from
the cell's start repeats its episode to the last bit (`StressMap.actions`). Re-running the policy
there would not quite: torch's batch-of-one path (a matrix-vector product) rounds differently
from the batched one (~1e-6), enough to shift an episode by a step.

A cell is *collision-free* when lab.sim accepts it as a start (or goal) of an episode: the robot
of ``env_kwargs`` stands there without touching an obstacle or a wall. Other cells get no
episode (`BLOCKED`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

from lab.sim import DEFAULT_SPEC, NavEnv, NavVecEnv, World, WorldError, free_points

#: Outcome codes in a map's ``outcome`` array.
BLOCKED, GOAL, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOME_CODES = {"goal": GOAL, "collision": COLLISION, "timeout": TIMEOUT}
OUTCOME_NAMES = {v: k for k, v in OUTCOME_CODES.items()}
MAX_CELLS = 64  # per side
MAX_HEADINGS = 8
# An env without a step limit runs map episodes capped at the default limit.
DEFAULT_STEPS = DEFAULT_SPEC.max_episode_steps

Cancel = Callable[[], bool]


class Acts(Protocol):
    """A lab.algos Policy (deterministic or sampling), or anything with ``act(obs[B, d])``."""

    def act(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class GridSpec:
    """The grid of a map: ``nx`` × ``ny`` cells over the arena, ``headings`` start yaws per
    cell (evenly spaced from 0, i.e. +x, counter-clockwise; a goal map uses the start's yaw)."""

    nx: int = 24
    ny: int = 24
    headings: int = 4

    def __post_init__(self) -> None:
        for name, low, high in (("nx", 2, MAX_CELLS), ("ny", 2, MAX_CELLS)):
            value = getattr(self, name)
            if not isinstance(value, int) or not low <= value <= high:
                raise ValueError(
                    f"grid.{name}: must be a whole number in {low}..{high}, got {value!r}"
                )
        if not isinstance(self.headings, int) or not 1 <= self.headings <= MAX_HEADINGS:
            raise ValueError(
                f"grid.headings: must be a whole number in 1..{MAX_HEADINGS}, got {self.headings!r}"
            )

    def centres(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres (xs [nx], ys [ny]) over ``world``'s arena (centred on the origin)."""
        w, h = world.arena.width, world.arena.height
        xs = (np.arange(self.nx) + 0.5) / self.nx * w - w / 2
        ys = (np.arange(self.ny) + 0.5) / self.ny * h - h / 2
        return xs, ys

    def yaws(self) -> np.ndarray:
        """The start headings (rad) of a stress map's cells."""
        return np.arange(self.headings) * (2 * math.pi / self.headings)


@dataclass(frozen=True)
class Rollouts:
    """B episodes run side by side: ``outcome`` (int8, `OUTCOME_CODES`), ``steps`` (int32),
    ``returns`` (float64); with ``record_paths`` the positions ``paths`` [T + 1, B, 2] (row 0
    the starts; an ended episode repeats its last position) and the ``actions`` [T, B, 2] the
    policy took (float32, zero after an episode's end). T is the longest episode's length."""

    outcome: np.ndarray = field(repr=False)
    steps: np.ndarray = field(repr=False)
    returns: np.ndarray
    paths: np.ndarray | None = None
    actions: np.ndarray | None = None


def rollouts(
    policy: Acts,
    world: World,
    starts: Sequence[Mapping[str, float]],
    goals: Sequence[Mapping[str, float]],
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    record_paths: bool = False,
    cancel: Cancel | None = None,
) -> Rollouts | None:
    """Run one episode per (start, goal) pair in ``world`` with ``policy``, all in one batch.

    ``starts`` are pose dicts (x, y, yaw), ``goals`` point dicts (x, y), equally many (or one
    goal for all). Episode i is what ``NavEnv(world, **env_kwargs)`` does after
    ``reset(seed=seed + i, options={"start": starts[i], "goal": goals[i]})``. A start or goal
    where the robot does not fit raises lab.sim's ``WorldError`` naming it. Returns None as soon
    as ``cancel()`` is true (checked every step), so a newer request can take over."""
    n = len(starts)
    if n == 0:
        raise ValueError("starts: need at least one start")
    if len(goals) not in (1, n):
        raise ValueError(f"goals: need 1 or {n} goals, got {len(goals)}")
    goal_list = [dict(g) for g in goals] * (n if len(goals) == 1 else 1)
    kwargs = _kwargs(env_kwargs)
    venv = NavVecEnv(num_envs=n, worlds=world, autoreset_mode="Disabled", **kwargs)
    obs, info = venv.reset(
        seed=seed, options={"start": [dict(s) for s in starts], "goal": goal_list}
    )
    limit = kwargs["max_episode_steps"]
    live = np.ones(n, dtype=np.bool_)
    outcome = np.zeros(n, dtype=np.int8)
    steps = np.zeros(n, dtype=np.int32)
    returns = np.zeros(n)
    paths = [info["pose"][:, :2].astype(np.float32)] if record_paths else None
    taken: list[np.ndarray] = []
    actions = np.zeros((n, 2), dtype=np.float32)
    for t in range(1, limit + 1):
        if cancel is not None and cancel():
            return None
        actions[live] = policy.act(obs[live])
        obs, reward, terminated, truncated, info = venv.step(actions, active=live)
        returns += reward
        if paths is not None:
            paths.append(info["pose"][:, :2].astype(np.float32))
            taken.append(np.where(live[:, None], actions, 0.0).astype(np.float32))
        ended = (terminated | truncated) & live
        for i in np.flatnonzero(ended):
            outcome[i] = OUTCOME_CODES[info["outcome"][i] or "timeout"]
        steps[ended] = t
        live &= ~ended
        if not live.any():
            break
    if paths is None:
        return Rollouts(outcome, steps, returns)
    return Rollouts(outcome, steps, returns, np.stack(paths), np.stack(taken))


@dataclass(frozen=True)
class StressMap:
    """The result of `stress_map` (``kind`` "start": cells are starts, ``fixed`` the goal) or
    `goal_map` (``kind`` "goal": cells are goals, ``fixed`` the start).

    ``outcome`` and ``steps`` are [ny, nx, H] (H = the headings of a stress map, 1 for a goal
    map); ``outcome`` is `BLOCKED` where the robot does not fit, else `GOAL` / `COLLISION` /
    `TIMEOUT`, ``steps`` the episode's length (0 where blocked). ``yaws`` [H] are the starts'
    headings, ``max_steps`` the episode limit, ``wall_s`` what computing it took.
    ``taken`` [T, E, 2] holds the actions of the E episodes, in ``outcome``'s order of its
    non-blocked entries (`actions` finds a cell's)."""

    BLOCKED: ClassVar[int] = BLOCKED
    CODES: ClassVar[dict[str, int]] = OUTCOME_CODES

    kind: Literal["start", "goal"]
    xs: np.ndarray = field(repr=False)
    ys: np.ndarray = field(repr=False)
    yaws: np.ndarray = field(repr=False)
    outcome: np.ndarray = field(repr=False)
    steps: np.ndarray = field(repr=False)
    fixed: dict[str, float]
    max_steps: int
    wall_s: float
    taken: np.ndarray = field(repr=False)

    @property
    def episodes(self) -> int:
        """How many episodes were run (collision-free cells × headings)."""
        return int(np.count_nonzero(self.outcome))

    def count(self, outcome: str) -> int:
        """Episodes that ended in ``outcome`` ("goal", "collision", "timeout")."""
        return int(np.count_nonzero(self.outcome == OUTCOME_CODES[outcome]))

    @property
    def success_rate(self) -> float:
        """The fraction of episodes that reached the goal (nan when no cell is free)."""
        return self.count("goal") / self.episodes if self.episodes else math.nan

    def cell_at(self, x: float, y: float) -> tuple[int, int] | None:
        """(ix, iy) of the cell holding point (x, y), or None outside the grid."""
        dx, dy = self.xs[1] - self.xs[0], self.ys[1] - self.ys[0]
        ix = math.floor((x - (self.xs[0] - dx / 2)) / dx)
        iy = math.floor((y - (self.ys[0] - dy / 2)) / dy)
        if 0 <= ix < len(self.xs) and 0 <= iy < len(self.ys):
            return ix, iy
        return None

    def episode(self, ix: int, iy: int, k: int = 0) -> tuple[dict[str, float], dict[str, float]]:
        """(start, goal) of the episode of cell (ix, iy), heading ``k``: what replays it."""
        x, y = float(self.xs[ix]), float(self.ys[iy])
        if self.kind == "start":
            return {"x": x, "y": y, "yaw": float(self.yaws[k])}, dict(self.fixed)
        return dict(self.fixed), {"x": x, "y": y}

    def actions(self, ix: int, iy: int, k: int = 0) -> np.ndarray:
        """The actions [steps, 2] of cell (ix, iy)'s episode with heading ``k`` (empty for a
        blocked cell): stepping a NavEnv reset at `episode` with them repeats the episode."""
        flat = (iy * len(self.xs) + ix) * self.outcome.shape[2] + k
        if self.outcome.ravel()[flat] == BLOCKED:
            return np.zeros((0, 2), dtype=np.float32)
        e = int(np.count_nonzero(self.outcome.ravel()[:flat]))
        return self.taken[: self.steps.ravel()[flat], e]


def free_cells(
    world: World,
    points: np.ndarray,
    other: Mapping[str, float],
    env_kwargs: Mapping[str, Any] | None,
    as_start: bool,
) -> np.ndarray:
    """bool [K]: whether lab.sim starts an episode with each point [K, 2] as the start (or the
    goal, ``as_start`` False) and ``other`` as the goal (or the start): where the robot of
    ``env_kwargs`` fits (``lab.sim.free_points``). Raises the ``WorldError`` of ``other``
    itself when no episode can use it."""
    radius = NavEnv(world=world, **_kwargs(env_kwargs)).unwrapped.robot.radius
    x, y = float(other["x"]), float(other["y"])
    if not free_points(world, np.array([[x, y]]), radius)[0]:
        raise WorldError(
            f"{'goal' if as_start else 'start'}: ({x:g}, {y:g}) is outside the arena or puts "
            f"the robot (radius {radius:g} m) in collision"
        )
    return free_points(world, points, radius)


def stress_map(
    policy: Acts,
    world: World,
    goal: Mapping[str, float],
    env_kwargs: Mapping[str, Any] | None = None,
    grid: GridSpec = GridSpec(),
    *,
    seed: int = 0,
    cancel: Cancel | None = None,
) -> StressMap | None:
    """Episodes from every collision-free cell × heading of ``grid`` to ``goal`` (x, y).
    None when cancelled (`rollouts`)."""
    return _map("start", policy, world, goal, env_kwargs, grid, seed, cancel)


def goal_map(
    policy: Acts,
    world: World,
    start: Mapping[str, float],
    env_kwargs: Mapping[str, Any] | None = None,
    grid: GridSpec = GridSpec(),
    *,
    seed: int = 0,
    cancel: Cancel | None = None,
) -> StressMap | None:
    """Episodes from ``start`` (x, y, yaw) to every collision-free cell of ``grid`` as the goal
    (``grid.headings`` is not used). None when cancelled (`rollouts`)."""
    return _map("goal", policy, world, start, env_kwargs, grid, seed, cancel)


def _map(
    kind: Literal["start", "goal"],
    policy: Acts,
    world: World,
    fixed: Mapping[str, float],
    env_kwargs: Mapping[str, Any] | None,
    grid: GridSpec,
    seed: int,
    cancel: Cancel | None,
) -> StressMap | None:
    began = time.perf_counter()
    fixed = {k: float(v) for k, v in fixed.items()}
    xs, ys = grid.centres(world)
    gx, gy = np.meshgrid(xs, ys)  # [ny, nx]
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)
    ok = free_cells(world, points, fixed, env_kwargs, as_start=kind == "start")
    yaws = grid.yaws() if kind == "start" else np.array([fixed.get("yaw", 0.0)])
    cells = np.flatnonzero(ok)
    h = len(yaws)
    outcome = np.zeros((len(points), h), dtype=np.int8)
    steps = np.zeros((len(points), h), dtype=np.int32)
    limit = _kwargs(env_kwargs)["max_episode_steps"]
    if len(cells):
        pts = [(float(points[c, 0]), float(points[c, 1])) for c in cells]
        if kind == "start":
            starts = [{"x": x, "y": y, "yaw": float(a)} for x, y in pts for a in yaws]
            goals = [fixed]
        else:
            starts = [fixed]
            goals = [{"x": x, "y": y} for x, y in pts]
            starts = starts * len(goals)
        run = rollouts(
            policy, world, starts, goals, env_kwargs, seed=seed, record_paths=True, cancel=cancel
        )
        if run is None:
            return None
        outcome[cells] = run.outcome.reshape(len(cells), h)
        steps[cells] = run.steps.reshape(len(cells), h)
        taken = run.actions
    else:
        taken = np.zeros((0, 0, 2), dtype=np.float32)
    shape = (grid.ny, grid.nx, h)
    return StressMap(
        kind=kind,
        xs=xs,
        ys=ys,
        yaws=yaws,
        outcome=outcome.reshape(shape),
        steps=steps.reshape(shape),
        fixed=fixed,
        max_steps=limit,
        wall_s=time.perf_counter() - began,
        taken=taken,
    )


def _kwargs(env_kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """NavEnv keyword arguments for map episodes: no planner (SPL is not needed), and an env
    without a step limit capped at the default limit (``DEFAULT_STEPS``) so every episode
    ends."""
    kwargs = {"shortest_path": False, **dict(env_kwargs or {})}
    kwargs["max_episode_steps"] = int(kwargs.get("max_episode_steps") or DEFAULT_STEPS)
    return kwargs
