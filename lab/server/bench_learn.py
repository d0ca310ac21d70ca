"""`lab bench learn`: time to competence — held-out success against training wall-clock.

Each learner trains from scratch on one world while a *training clock* runs. At every
``eval_every_s`` seconds of that clock the clock is paused and the deterministic policy drives a
fixed held-out episode set (:func:`heldout_set`: 100 episodes whose seed is disjoint from model
selection's; for ``random`` the 100 held-out layouts), so evaluation costs no learner any
training time. A learner's row records the first training-clock seconds and env steps at which
held-out success reached 0.80, 0.90 and 0.95 (None where never) and the success at the budget.

Learners (``--learners``, run one after another in this process so that their ratios come from
one machine state, torch at 1 thread):

- ``lab`` — the default recipe (lab.server.recipes) a user gets who does not choose;
  ``lab-ppo``, ``lab-sac``, ``lab-td3``, ``lab-ddpg`` — each algorithm's default recipe;
  ``lab:<file.toml>`` — any experiment file (its world replaced by the benchmark's);
- ``sb3-ppo``, ``sb3-sac`` — Stable-Baselines3 with its own defaults (PPO on 8 envs as its
  documentation's examples, SAC on one), on the same env (``DummyVecEnv`` of NavEnvs with the
  recipe's robot, LiDAR, reward and time limit) and the same held-out set and clock.

Every learner trains on the same task definition (the default recipe's env settings), and every
evaluation uses the same episode time limit (`HELDOUT_MAX_STEPS`), so the rows compare learners,
not tasks. ``init_from`` warm-starts the lab learners from a policy (the warm-start row).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lab.algos import make_agent
from lab.server.checkpoint import checkpoint_config
from lab.server.config import ExperimentConfig
from lab.server.evaluate import evaluate
from lab.server.policies import resolve_policy
from lab.server.recipes import DEFAULT_ALGO, recipe, world_table
from lab.server.warm_start import warm_start, with_source_settings

log = logging.getLogger(__name__)

THRESHOLDS = (0.80, 0.90, 0.95)
HELDOUT_SEED = 20260  # the navigation table's held-out episode seed (model selection: 10000)
HELDOUT_EPISODES = 100
HELDOUT_LAYOUT_SEED = 900_000  # layout k of the held-out `random` set: World.preset("random", k+)
HELDOUT_MAX_STEPS = 500  # every evaluation's time limit (50 s at dt 0.1), whatever a learner trains
SB3_LEARNERS = ("sb3-ppo", "sb3-sac")
LAB_ALGOS = ("ppo", "sac", "td3", "ddpg")


def heldout_worlds(world: str) -> list:
    """The held-out worlds for `world`: the 100 fixed held-out layouts for ``random``, else
    that one world (a preset name or a world JSON file)."""
    from lab.sim import World

    if world == "random":
        return [World.preset("random", seed=HELDOUT_LAYOUT_SEED + k) for k in range(100)]
    if world in World.presets():
        return [World.preset(world)]
    path = Path(world)
    if not path.is_file():
        raise FileNotFoundError(
            f"world: {world!r} is neither a preset ({', '.join(World.presets())}) nor a file"
        )
    return [World.from_json(path)]


def parse_learners(text: str) -> tuple[str, ...]:
    """A comma-separated list of learner names (checked by `learner_config` later)."""
    learners = tuple(part.strip() for part in text.split(",") if part.strip())
    if not learners:
        raise ValueError("learners: give at least one learner")
    return learners


def learner_config(learner: str, world: str, init_from: str | None = None) -> ExperimentConfig:
    """The experiment a lab learner trains: a recipe or an experiment file, on `world`."""
    if learner == "lab":
        cfg = recipe(DEFAULT_ALGO)
    elif learner.startswith("lab-") and learner[4:] in LAB_ALGOS:
        cfg = recipe(learner[4:])
    elif learner.startswith("lab:"):
        cfg = ExperimentConfig.from_toml(learner[4:])
    else:
        allowed = ", ".join(["lab", *(f"lab-{a}" for a in LAB_ALGOS), "lab:<file.toml>",
                             *SB3_LEARNERS])  # fmt: skip
        raise ValueError(f"learners: unknown learner {learner!r} (allowed: {allowed})")
    data = cfg.to_dict()
    data["world"] = world_table(world)
    if init_from is not None:
        source = checkpoint_config(resolve_policy(init_from))
        data = with_source_settings(data, source)
        data["train"]["init_from"] = init_from
    return ExperimentConfig.from_dict(data)


@dataclass
class Clock:
    """Training wall-clock: runs between `resume` and `pause` only."""

    spent: float = 0.0
    _since: float | None = None

    def resume(self) -> None:
        self._since = time.perf_counter()

    def pause(self) -> None:
        if self._since is not None:
            self.spent += time.perf_counter() - self._since
            self._since = None

    def read(self) -> float:
        running = time.perf_counter() - self._since if self._since is not None else 0.0
        return self.spent + running


@dataclass
class Curve:
    """What one learner's held-out evaluations measured: (train seconds, env steps, success)."""

    points: list[tuple[float, int, float]] = field(default_factory=list)
    eval_s: float = 0.0

    def first(self, threshold: float, budget_s: float = math.inf) -> tuple[float, int] | None:
        """(seconds, steps) of the first evaluation at or above `threshold` within `budget_s`
        (the final evaluation can come later, a PPO update in flight: that does not count)."""
        for seconds, steps, success in self.points:
            if seconds <= budget_s and success >= threshold - 1e-9:
                return seconds, steps
        return None


class Schedule:
    """Decides, from the learner's loop, when to evaluate and when the budget is spent.

    `tick(steps, act)` is called after every vector step; it returns False once the training
    clock has passed the budget (after the final evaluation).
    """

    def __init__(
        self,
        budget_s: float,
        eval_every_s: float,
        heldout: Callable[[Any], float],
        stop_at: float | None = None,
    ) -> None:
        self.budget_s, self.eval_every_s = budget_s, eval_every_s
        self.heldout, self.stop_at = heldout, stop_at
        self.clock = Clock()
        self.curve = Curve()
        self.next_eval = eval_every_s
        self.done = False

    def start(self) -> None:
        self.clock.resume()

    def tick(self, steps: int, policy: Callable[[], Any]) -> bool:
        now = self.clock.read()
        if now < self.next_eval and now < self.budget_s:
            return True
        self.evaluate(steps, policy, now)
        while self.next_eval <= now:
            self.next_eval += self.eval_every_s
        reached = self.stop_at is not None and self.curve.points[-1][2] >= self.stop_at
        self.done = now >= self.budget_s or reached
        return not self.done

    def evaluate(self, steps: int, policy: Callable[[], Any], now: float | None = None) -> None:
        """Pause the clock, score `policy()` on the held-out set, resume."""
        self.clock.pause()
        now = self.clock.read() if now is None else now
        t0 = time.perf_counter()
        success = self.heldout(policy())
        self.curve.eval_s += time.perf_counter() - t0
        self.curve.points.append((now, steps, success))
        log.info("  %6.1f s  %8d steps  held-out success %.2f", now, steps, success)
        self.clock.resume()

    def finish(self, steps: int, policy: Callable[[], Any]) -> None:
        """A last evaluation when the learner stopped on its own before the budget."""
        self.clock.pause()
        if not self.done:
            self.evaluate(steps, policy)
            self.clock.pause()


def _train_lab(cfg: ExperimentConfig, seed: int, schedule: Schedule) -> None:
    envs = cfg.make_train_envs(cfg.train.num_envs, seed)
    agent = make_agent(cfg.algo.name, envs.single_observation_space, envs.single_action_space,
                       num_envs=cfg.train.num_envs, seed=seed, **cfg.algo.hparams)  # fmt: skip
    if cfg.train.init_from is not None:
        warm_start(agent, cfg, "runs")
    schedule.start()
    agent.learn(envs, cfg.train.total_steps, lambda ls: schedule.tick(ls.step, agent.policy))
    schedule.finish(agent.num_steps, agent.policy)
    envs.close()


class _SB3Policy:
    """A Stable-Baselines3 model as an `evaluate` policy (deterministic actions)."""

    def __init__(self, model) -> None:
        self.model = model

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions, _ = self.model.predict(obs, deterministic=True)
        return actions


def _train_sb3(learner: str, cfg: ExperimentConfig, seed: int, schedule: Schedule) -> None:
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from lab.sim import NavEnv

    world, kwargs = cfg.make_world(), cfg.env_kwargs()
    n_envs = 8 if learner == "sb3-ppo" else 1
    venv = DummyVecEnv(
        [lambda: NavEnv(world=world, shortest_path=False, **kwargs) for _ in range(n_envs)]
    )
    venv.seed(seed)
    algo = PPO if learner == "sb3-ppo" else SAC
    model = algo("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)

    class Tick(BaseCallback):
        def _on_step(self) -> bool:
            return schedule.tick(self.model.num_timesteps, lambda: _SB3Policy(self.model))

    schedule.start()
    model.learn(total_timesteps=10**12, callback=Tick())
    schedule.finish(model.num_timesteps, lambda: _SB3Policy(model))
    venv.close()


def warm_up(cfg: ExperimentConfig) -> None:
    """Compile the simulator's kernels (numba JIT, a few seconds on a cold cache) and the
    evaluation path before any clock runs, so no learner pays for them."""
    envs = cfg.make_train_envs(2, 0)
    envs.reset(seed=0)
    for _ in range(3):
        envs.step(np.stack([envs.single_action_space.sample() for _ in range(2)]))
    envs.close()
    env = cfg.make_eval_env()
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def bench_learner(
    learner: str,
    world: str,
    seed: int,
    budget_s: float,
    eval_every_s: float,
    init_from: str | None = None,
    stop_at: float | None = None,
) -> dict[str, Any]:
    """Train one learner from scratch (or from `init_from`) and measure its time to competence.

    Returns the JSON row (see the module docstring) with its curve under "curve".
    """
    if budget_s <= 0 or eval_every_s <= 0:
        raise ValueError(f"budget_s, eval_every_s: must be > 0, got {budget_s}, {eval_every_s}")
    torch.set_num_threads(1)
    base = learner_config("lab" if learner in SB3_LEARNERS else learner, world, init_from)
    eval_cfg = base.with_overrides({"env.max_episode_steps": HELDOUT_MAX_STEPS})
    worlds = heldout_worlds(world)

    def heldout(policy) -> float:
        result = evaluate(policy, worlds, episodes=HELDOUT_EPISODES, seed=HELDOUT_SEED,
                          config=eval_cfg)  # fmt: skip
        return result.success_rate

    warm_up(base)
    schedule = Schedule(budget_s, eval_every_s, heldout, stop_at)
    log.info("%s on %s, seed %d", learner, world, seed)
    if learner in SB3_LEARNERS:
        _train_sb3(learner, base, seed, schedule)
    else:
        _train_lab(base, seed, schedule)
    return _row(learner, world, seed, budget_s, schedule.curve)


def _row(learner: str, world: str, seed: int, budget_s: float, curve: Curve) -> dict[str, Any]:
    row: dict[str, Any] = {"learner": learner, "world": world, "seed": seed}
    for threshold in THRESHOLDS:
        hit = curve.first(threshold, budget_s)
        tag = round(threshold * 100)
        row[f"t{tag}_s"] = None if hit is None else round(hit[0], 2)
        row[f"steps{tag}"] = None if hit is None else hit[1]
    row["success_final"] = curve.points[-1][2] if curve.points else None
    row["budget_s"] = budget_s
    row["eval_s"] = round(curve.eval_s, 2)
    row["curve"] = [[round(s, 2), n, p] for s, n, p in curve.points]
    return row


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per learner: median t90 / t95 (a seed that never got there counts at the budget, so the
    median is an upper bound where marked) and how many seeds reached each threshold."""
    out = []
    for learner in dict.fromkeys(r["learner"] for r in rows):
        mine = [r for r in rows if r["learner"] == learner]
        entry: dict[str, Any] = {"learner": learner, "seeds": len(mine)}
        for threshold in THRESHOLDS:
            tag = round(threshold * 100)
            times = [r[f"t{tag}_s"] if r[f"t{tag}_s"] is not None else r["budget_s"] for r in mine]
            entry[f"median_t{tag}_s"] = float(np.median(times))
            entry[f"reached{tag}"] = sum(r[f"t{tag}_s"] is not None for r in mine)
        entry["median_success_final"] = float(np.median([r["success_final"] for r in mine]))
        out.append(entry)
    return out


def run_learn_benchmark(
    world: str = "cluttered",
    seeds: int = 5,
    learners: tuple[str, ...] = ("lab", "sb3-ppo", "sb3-sac"),
    budget_s: float = 120.0,
    eval_every_s: float | None = None,
    init_from: str | None = None,
    seed0: int = 0,
) -> dict[str, Any]:
    """Every learner × seed, one after another; ``{"rows": [...], "summary": [...]}``."""
    if seeds < 1:
        raise ValueError(f"seeds: must be >= 1, got {seeds}")
    if budget_s <= 0:
        raise ValueError(f"budget_s: must be > 0, got {budget_s}")
    if eval_every_s is not None and eval_every_s <= 0:
        raise ValueError(f"eval_every_s: must be > 0, got {eval_every_s}")
    heldout_worlds(world)  # every argument is checked before the first learner trains
    for learner in learners:
        if learner not in SB3_LEARNERS:
            learner_config(learner, world, init_from)
    every = eval_every_s if eval_every_s is not None else max(budget_s / 30.0, 0.5)
    rows = [
        bench_learner(learner, world, seed0 + s, budget_s, every, init_from)
        for learner in learners
        for s in range(seeds)
    ]
    return {"rows": rows, "summary": summarise(rows)}


def plot_learning(result: dict[str, Any], path: str | Path) -> Path:
    """Held-out success against training seconds: per learner the median over seeds and the
    band between the lowest and highest seed (each seed's curve held flat between its
    evaluations), with the 0.90 and 0.95 thresholds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    budget = max(r["budget_s"] for r in rows)
    grid = np.linspace(0.0, budget, 400)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=120)
    for learner in dict.fromkeys(r["learner"] for r in rows):
        curves = []
        for r in (r for r in rows if r["learner"] == learner):
            t = np.array([p[0] for p in r["curve"]] or [0.0])
            y = np.array([p[2] for p in r["curve"]] or [0.0])
            idx = np.searchsorted(t, grid, side="right") - 1
            curves.append(np.where(idx >= 0, y[np.clip(idx, 0, None)], 0.0))
        stack = np.stack(curves)
        (line,) = ax.plot(grid, np.median(stack, 0), label=f"{learner} ({len(curves)} seeds)")
        ax.fill_between(grid, stack.min(0), stack.max(0), color=line.get_color(), alpha=0.2)
    for level in (0.90, 0.95):
        ax.axhline(level, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("training wall-clock (s), evaluations excluded")
    ax.set_ylabel(f"held-out success ({HELDOUT_EPISODES} episodes)")
    ax.set_ylim(0.0, 1.0)
    ax.set_xlim(0.0, budget)
    ax.set_title(f"Time to competence on {Path(rows[0]['world']).stem}")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def format_table(result: dict[str, Any]) -> str:
    """The summary as a fixed-width text table."""
    lines = [f"{'learner':<28}{'seeds':>6}{'t80 s':>9}{'t90 s':>9}{'t95 s':>9}"
             f"{'reached 90':>12}{'final':>8}"]  # fmt: skip
    for s in result["summary"]:
        lines.append(
            f"{s['learner']:<28}{s['seeds']:>6}{s['median_t80_s']:>9.1f}{s['median_t90_s']:>9.1f}"
            f"{s['median_t95_s']:>9.1f}{s['reached90']:>9}/{s['seeds']:<2}"
            f"{s['median_success_final']:>8.2f}"
        )
    return "\n".join(lines)
