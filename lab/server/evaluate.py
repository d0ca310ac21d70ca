"""Policy evaluation: success / collision / timeout rates, SPL, time to goal, return, spinning.

A deterministic policy drives a fixed, seeded set of episodes: episode i runs in
worlds[i % len(worlds)] after `reset(seed=episode_seed(seed, i))`, so the same seed always
gives the same start/goal pairs (and procedural layouts) whatever the batch size. Episodes run
in a pool of ``num_envs`` envs stepped in lockstep, so the policy sees one batched forward pass
per step while each episode keeps its own exact seed. For navigation the pool is one NavVecEnv
without autoreset, each env reset alone with its episode's seed and world and stepped only
while its episode runs: exactly the episodes of single NavEnvs, with one compiled step for the
whole pool instead of one Python call per env (about 5× less wall-clock per evaluation).

SPL follows Anderson et al. 2018: mean of S_i · l_i / max(p_i, l_i) with p_i the path driven
(info["path_length"]) and l_i the shortest collision-free path to success: the sim's shortest
path to the goal point (info["shortest_path"]) minus the goal radius, since an episode succeeds
on entering that disc (without the correction any detour shorter than the radius would be free).

Spinning: an episode counts as a spin when the robot turns more than 2π·SPIN_TURNS in total
(sum of |Δyaw|) while not getting SPIN_PROGRESS_M closer to the goal than its best distance so
far — the in-place spinning and circling every TurtleBot3 DRL repo reports.

A Gymnasium env (`env.id`) is evaluated the same way — a pool of `make_eval_env()` envs,
episode i reset with `episode_seed(seed, i)` — but only its return and whether it was truncated
(timeout_rate) mean anything there: success, collision and SPL are NaN (`summarise_gym`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from lab.server.config import ExperimentConfig, train_device
from lab.server.config_sections import MAX_SEED
from lab.server.errors import ParameterError
from lab.server.metrics_io import EVAL_JSON_KEYS
from lab.sim import World

SPIN_TURNS = 2.0
SPIN_PROGRESS_M = 0.1
OUTCOMES = ("goal", "collision", "timeout")


class ActsOnBatch(Protocol):
    def act(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass
class EpisodeRecord:
    """One evaluation episode."""

    index: int
    seed: int
    world: int
    outcome: str
    ret: float
    length: int
    path_length: float
    shortest_path: float
    spun: bool
    closest: float = math.nan  # m, the nearest the robot came to the goal (nan: Gymnasium env)


@dataclass
class EvalResult:
    """Aggregate evaluation metrics plus the per-episode records behind them."""

    episodes: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    spl: float
    mean_return: float
    mean_time_to_goal_s: float | None
    spins: int | None  # None for a Gymnasium env
    records: list[EpisodeRecord] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The `lab eval --json` keys, exactly."""
        d = asdict(self)
        return {k: d[k] for k in EVAL_JSON_KEYS}

    def to_row(self, step: int) -> dict[str, Any]:
        """An evals.csv row (the JSON keys plus step and spins)."""
        return {"step": step, **self.to_dict(), "spins": self.spins}


def episode_seed(seed: int, index: int) -> int:
    """The reset seed of evaluation episode `index` (a stream independent of training seeds)."""
    return int(np.random.SeedSequence([seed, index, 0x5EED]).generate_state(1)[0])


def resolve_worlds(worlds: Any) -> list[World]:
    """The evaluation worlds of ``worlds``: each item (or ``worlds`` itself, when not a list)
    is a folder, whose ``*.json`` files are worlds in name order, or anything World.resolve
    takes (a World, a dict, a preset name, a JSON file)."""
    items = worlds if isinstance(worlds, list | tuple) else [worlds]
    out: list[World] = []
    for item in items:
        if isinstance(item, str | Path) and Path(item).is_dir():
            files = sorted(Path(item).glob("*.json"))
            if not files:
                raise FileNotFoundError(f"no world files (*.json) in folder {item}")
            out.extend(World.resolve(f) for f in files)
        else:
            out.append(World.resolve(item))
    if not out:
        raise ValueError("no evaluation worlds given")
    return out


class _SpinTracker:
    """Total turning since the last real progress towards the goal."""

    def __init__(self, yaw: float, distance: float) -> None:
        self.yaw, self.best, self.turned, self.spun = yaw, distance, 0.0, False

    def update(self, yaw: float, distance: float) -> None:
        self.turned += abs(math.remainder(yaw - self.yaw, 2 * math.pi))
        self.yaw = yaw
        if distance < self.best - SPIN_PROGRESS_M:
            self.best, self.turned = distance, 0.0
        if self.turned > 2 * math.pi * SPIN_TURNS:
            self.spun = True


class _Slot:
    """One env of the pool and the episode it is running: a Gymnasium env, for which an
    episode is its return, its length and whether it was truncated ("timeout") or terminated."""

    def __init__(self, env) -> None:
        self.env = env
        self.index = -1
        self.obs: np.ndarray | None = None

    def start(self, index: int, seed: int) -> None:
        self.index, self.seed = index, seed
        self.obs, _ = self._reset(index, seed)
        self.ret, self.length = 0.0, 0

    def _reset(self, index: int, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        return self.env.reset(seed=seed)

    def observe(self, info: dict[str, Any]) -> None:
        """Follow the episode after a step (nothing to follow here)."""

    def record(self, info: dict[str, Any], truncated: bool) -> EpisodeRecord:
        return EpisodeRecord(
            index=self.index,
            seed=self.seed,
            world=0,
            outcome="timeout" if truncated else "terminated",
            ret=self.ret,
            length=self.length,
            path_length=math.nan,
            shortest_path=math.nan,
            spun=False,
        )


class _NavPool:
    """The navigation pool: one NavVecEnv (autoreset disabled) whose env k runs one episode
    at a time, reset alone with that episode's seed and world and stepped only while it runs,
    so each episode is exactly the one a single NavEnv gives (`NavVecEnv`'s guarantee)."""

    def __init__(self, env, worlds: list[World]) -> None:
        self.env, self.worlds, self.size = env, worlds, env.num_envs
        self.index = np.full(self.size, -1)
        self.seed = np.zeros(self.size, dtype=np.int64)
        self.ret = np.zeros(self.size)
        self.length = np.zeros(self.size, dtype=np.int64)
        self.spin: list[_SpinTracker | None] = [None] * self.size
        self.closest = np.full(self.size, math.inf)
        self.obs = np.zeros((self.size, *env.single_observation_space.shape), dtype=np.float32)

    def start(self, k: int, index: int, seed: int) -> None:
        seeds: list[int | None] = [None] * self.size
        seeds[k] = seed
        mask = np.zeros(self.size, dtype=np.bool_)
        mask[k] = True
        world = self.worlds[index % len(self.worlds)]
        obs, info = self.env.reset(seed=seeds, options={"reset_mask": mask, "world": world})
        self.obs[k] = obs[k]
        self.index[k], self.seed[k], self.ret[k], self.length[k] = index, seed, 0.0, 0
        self.closest[k] = float(info["distance_to_goal"][k])
        self.spin[k] = _SpinTracker(float(info["pose"][k, 2]), self.closest[k])

    def step(self, active: np.ndarray, actions: np.ndarray) -> list[tuple[int, EpisodeRecord]]:
        """Step the active envs (``actions`` in their order); (env, record) of those that
        ended, in env order."""
        full = np.zeros((self.size, 2))
        full[active] = actions
        obs, rewards, terminated, truncated, info = self.env.step(full, active=active)
        ended: list[tuple[int, EpisodeRecord]] = []
        for k in np.flatnonzero(active).tolist():
            self.obs[k] = obs[k]
            self.ret[k] += rewards[k]
            self.length[k] += 1
            distance = float(info["distance_to_goal"][k])
            self.spin[k].update(float(info["pose"][k, 2]), distance)
            self.closest[k] = min(self.closest[k], distance)
            if terminated[k] or truncated[k]:
                ended.append((k, self._record(k, info, bool(truncated[k]))))
        return ended

    def _record(self, k: int, info: dict[str, Any], truncated: bool) -> EpisodeRecord:
        outcome = info["outcome"][k] or ("timeout" if truncated else "collision")
        return EpisodeRecord(
            index=int(self.index[k]),
            seed=int(self.seed[k]),
            world=int(self.index[k]) % len(self.worlds),
            outcome=str(outcome),
            ret=float(self.ret[k]),
            length=int(self.length[k]),
            path_length=float(info["path_length"][k]),
            shortest_path=float(info["shortest_path"][k]),
            spun=self.spin[k].spun,
            closest=float(self.closest[k]),
        )


def evaluate(
    policy: ActsOnBatch,
    worlds: Any = None,
    *,
    episodes: int = 100,
    seed: int = 0,
    config: ExperimentConfig | None = None,
    num_envs: int = 32,
    device: str | None = None,
) -> EvalResult:
    """Run `episodes` seeded episodes of `policy` and aggregate the navigation metrics.

    `config` supplies the robot/LiDAR/episode/reward settings (they must match what the policy
    was trained with); `worlds` defaults to the config's evaluation worlds. For a Gymnasium env
    (`env.id`) there are no worlds and only mean_return and timeout_rate are measured; the
    navigation metrics are NaN (mean_time_to_goal_s None, spins None, as without successes).
    ``device`` ("auto", "cpu", "cuda", "cuda:N"; None: where the policy is) moves a torch
    policy there first (in place) and runs its forward passes there.
    """
    _check_counts(episodes, seed, num_envs)
    if device is not None:
        target = train_device(device, key="device")  # a missing GPU fails here, named
        if isinstance(policy, torch.nn.Module):
            policy = policy.to(target)
    cfg = config if config is not None else ExperimentConfig()
    size = min(num_envs, episodes)
    if cfg.is_gym:
        if worlds is not None:
            raise ParameterError(
                "worlds",
                f"the policy runs Gymnasium env {cfg.env.id!r}, which has no worlds; leave it out",
            )
        slots = [_Slot(cfg.make_eval_env()) for _ in range(size)]
        try:
            records = _drive(policy, slots, episodes, seed)
        finally:
            for slot in slots:
                slot.env.close()
        return summarise_gym(records)
    world_list = resolve_worlds(worlds) if worlds is not None else cfg.make_eval_worlds()
    pool = _NavPool(cfg.make_eval_vec_env(size, world_list[0]), world_list)
    try:
        records = _drive_nav(policy, pool, episodes, seed)
    finally:
        pool.env.close()
    return summarise(records, cfg.env.dt, cfg.env.goal_radius)


def _drive(policy: ActsOnBatch, slots: list[_Slot], episodes: int, seed: int) -> list:
    """Episodes 0..episodes-1 on the pool in lockstep (one batched forward pass per step),
    episode i reset with episode_seed(seed, i); the records in episode order."""
    records: list[EpisodeRecord] = []
    next_index = 0
    active: list[_Slot] = []
    for slot in slots:
        slot.start(next_index, episode_seed(seed, next_index))
        active.append(slot)
        next_index += 1
    while active:
        actions = np.asarray(policy.act(np.stack([s.obs for s in active]).astype(np.float32)))
        still: list[_Slot] = []
        for slot, action in zip(active, actions, strict=True):
            slot.obs, reward, terminated, truncated, info = slot.env.step(action)
            slot.ret += float(reward)
            slot.length += 1
            slot.observe(info)
            if not (terminated or truncated):
                still.append(slot)
                continue
            records.append(slot.record(info, truncated))
            if next_index < episodes:
                slot.start(next_index, episode_seed(seed, next_index))
                next_index += 1
                still.append(slot)
        active = still
    return sorted(records, key=lambda r: r.index)


def _drive_nav(policy: ActsOnBatch, pool: _NavPool, episodes: int, seed: int) -> list:
    """`_drive` on the navigation pool: the same episodes, the same batches for the policy
    (the running envs in pool order), one vector step per lockstep."""
    records: list[EpisodeRecord] = []
    active = np.zeros(pool.size, dtype=np.bool_)
    for k in range(pool.size):
        pool.start(k, k, episode_seed(seed, k))
        active[k] = True
    next_index = pool.size
    while active.any():
        actions = np.asarray(policy.act(pool.obs[active]))
        for k, rec in pool.step(active, actions):
            records.append(rec)
            if next_index < episodes:
                pool.start(k, next_index, episode_seed(seed, next_index))
                next_index += 1
            else:
                active[k] = False
    return sorted(records, key=lambda r: r.index)


def check_episode_set(episodes: int, seed: int) -> None:
    """A ParameterError naming ``episodes`` or ``seed`` for a seeded set of episodes that
    cannot be run."""
    if episodes < 1:
        raise ParameterError("episodes", f"must be >= 1, got {episodes}")
    if not 0 <= seed <= MAX_SEED:
        raise ParameterError("seed", f"must be in 0..{MAX_SEED}, got {seed}")


def _check_counts(episodes: int, seed: int, num_envs: int) -> None:
    """`check_episode_set`, and a pool of at least one env."""
    check_episode_set(episodes, seed)
    if num_envs < 1:
        raise ParameterError("num_envs", f"must be >= 1, got {num_envs}")


def summarise(records: list[EpisodeRecord], dt: float, goal_radius: float) -> EvalResult:
    """Aggregate per-episode records into an EvalResult (see the module docstring for SPL)."""
    n = len(records)
    counts = {o: sum(r.outcome == o for r in records) for o in OUTCOMES}
    spl_terms = []
    for r in records:
        best = r.shortest_path - goal_radius
        ok = r.outcome == "goal" and math.isfinite(best) and best > 0
        spl_terms.append(best / max(r.path_length, best) if ok else 0.0)
    times = [r.length * dt for r in records if r.outcome == "goal"]
    return EvalResult(
        episodes=n,
        success_rate=counts["goal"] / n,
        collision_rate=counts["collision"] / n,
        timeout_rate=counts["timeout"] / n,
        spl=float(np.mean(spl_terms)),
        mean_return=float(np.mean([r.ret for r in records])),
        mean_time_to_goal_s=float(np.mean(times)) if times else None,
        spins=sum(r.spun for r in records),
        records=records,
    )


def summarise_gym(records: list[EpisodeRecord]) -> EvalResult:
    """Aggregate a Gymnasium env's episodes: mean return and the truncated fraction; the
    navigation metrics are NaN (None for time to goal and spins), so that best.pt ranks by
    return (metrics_io.eval_rank) and nobody reads a 0 % success rate into them."""
    return EvalResult(
        episodes=len(records),
        success_rate=math.nan,
        collision_rate=math.nan,
        timeout_rate=sum(r.outcome == "timeout" for r in records) / len(records),
        spl=math.nan,
        mean_return=float(np.mean([r.ret for r in records])),
        mean_time_to_goal_s=None,
        spins=None,
        records=records,
    )
