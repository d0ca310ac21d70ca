"""``lab bench sim``: env-steps/s of the batched simulator next to the per-env numpy oracle
(``lab.sim.oracle``, reported as impl "reference").

Every case drives seeded uniform random actions on ``cluttered`` for a fixed wall time, with
episodes ending (mostly in collisions) and restarting as they would in training; the vector
cases skip the shortest-path planner (training does not need it), the single
``gymnasium.make`` case runs with every default. All cases run in one process, one after the
other, so their ratios are meaningful even on a busy machine.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

from lab.sim.episodes import choose_start_goal
from lab.sim.geometry import compile_world
from lab.sim.lidar import LidarSpec
from lab.sim.oracle import OracleNav
from lab.sim.rewards import RewardSpec
from lab.sim.robot import ROBOTS
from lab.sim.vec_env import NavVecEnv
from lab.sim.world import World

BATCHES = (1, 64, 256, 1024)
BEAMS = (36, 360)
WORLD = "cluttered"


def _timed(step: Any, seconds: float, per_call: int) -> dict[str, float]:
    """Env-steps per wall-clock second and per CPU second of this process (the latter is what
    one dedicated core would do when other work shares the machine)."""
    step()  # warm-up (compilation is cached on disk, but caches and allocators are not)
    calls, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:  # at least one timed call, however long the OS keeps this process waiting
        step()
        calls += 1
        if (elapsed := time.perf_counter() - start) >= seconds:
            break
    cpu_elapsed = max(time.process_time() - cpu, 1e-9)
    return {
        "env_steps_per_s": round(calls * per_call / elapsed, 1),
        "env_steps_per_cpu_s": round(calls * per_call / cpu_elapsed, 1),
    }


def _batched(batch: int, beams: int, seconds: float) -> dict[str, float]:
    env = NavVecEnv(batch, WORLD, seed=0, lidar_beams=beams, shortest_path=False)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (64, batch, 2))
    k = [0]

    def step() -> None:
        env.step(actions[k[0] % 64])
        k[0] += 1

    return _timed(step, seconds, batch)


def _reference(batch: int, beams: int, seconds: float) -> dict[str, float]:
    world = World.preset(WORLD)
    robot = ROBOTS["burger"]
    geom = compile_world(world)
    rngs = [np.random.default_rng(i) for i in range(batch)]
    envs = [
        OracleNav(world, robot, LidarSpec(beams=beams), RewardSpec.from_config("default"))
        for _ in range(batch)
    ]

    def restart(i: int) -> None:
        start, goal, _ = choose_start_goal(world, geom, rngs[i], robot.radius, {}, None)
        envs[i].reset(start, goal)

    for i in range(batch):
        restart(i)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (64, batch, 2))
    k = [0]

    def step() -> None:
        a = actions[k[0] % 64]
        for i, env in enumerate(envs):
            if env.step(a[i])[2] is not None:
                restart(i)
        k[0] += 1

    return _timed(step, seconds, batch)


def _single_make(seconds: float) -> dict[str, float]:
    env = gym.make("lab/MaplessNav-v0", world=WORLD)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (64, 2)).astype(np.float32)
    k = [0]

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(actions[k[0] % 64])
        if terminated or truncated:
            env.reset()
        k[0] += 1

    return _timed(step, seconds, 1)


def run_sim_benchmark(
    seconds: float = 1.0,
    batches: tuple[int, ...] | None = None,
    beams: tuple[int, ...] | None = None,
) -> list[dict[str, Any]]:
    """One row per case: impl, batch, beams, world, shortest_path, env_steps_per_s and
    env_steps_per_cpu_s
    (``batches``/``beams`` default to BATCHES × BEAMS, the issue's grid)."""
    if not seconds > 0:
        raise ValueError(f"seconds: must be > 0, got {seconds}")
    import lab.sim  # noqa: F401  (registers lab/MaplessNav-v0)

    rows = [
        {
            "impl": "gymnasium.make",
            "batch": 1,
            "beams": 36,
            "world": WORLD,
            "shortest_path": True,
            **_single_make(seconds),
        }
    ]
    for impl, run in (("batched", _batched), ("reference", _reference)):
        for n in beams or BEAMS:
            for batch in batches or BATCHES:
                rows.append(
                    {
                        "impl": impl,
                        "batch": batch,
                        "beams": n,
                        "world": WORLD,
                        "shortest_path": False,
                        **run(batch, n, seconds),
                    }
                )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """Rows as an aligned text table, with the batched/reference speed-up where both exist."""
    ref = {(r["batch"], r["beams"]): r["env_steps_per_s"] for r in rows if r["impl"] == "reference"}
    lines = [
        f"{'impl':<15} {'batch':>5} {'beams':>5} {'steps/s':>12} {'steps/cpu-s':>12} "
        f"{'speed-up':>9}"
    ]
    for r in rows:
        base = ref.get((r["batch"], r["beams"])) if r["impl"] == "batched" else None
        ratio = f"{r['env_steps_per_s'] / base:8.1f}x" if base else ""
        lines.append(
            f"{r['impl']:<15} {r['batch']:>5} {r['beams']:>5} "
            f"{r['env_steps_per_s']:>12,.0f} {r['env_steps_per_cpu_s']:>12,.0f} {ratio:>9}"
        )
    return "\n".join(lines)
