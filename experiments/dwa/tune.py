"""Tune the shipped DWA planner's cost weights once, on the training worlds, and write them.

    nice -n 19 .venv/bin/python -m experiments.dwa.tune    # the grid; writes lab/policies/dwa.toml

A small grid over the two weights that trade the goal against safety — ``w_heading`` and
``w_clearance`` (``w_progress`` = 1 sets the scale) — and the angular acceleration limit
``acc_w``: TurtleBot3's navigation default (3.2 rad/s², what a ROS user runs) or the
simulator's, which has none (56.8 rad/s² reaches any ω from any other in one 0.1 s period,
as the learned policies may); the other parameters keep lab.sim.dwa's defaults. Each setting drives
``EPISODES_PER_WORLD`` episodes in each training world (`TUNE_WORLDS`: the presets policies
train on and the procedural ``random`` generator, random start/goal, 400-step episodes),
reset with ``episode_seed(TUNE_SEED, i)`` — a seed stream no held-out set uses (those are
20260 for the navigation table, 31337 for the tests; the held-out layouts are fixed seeds of
their own, lab.server.eval_sets). The best setting by mean success over the worlds (then
SPL) is written to lab/policies/dwa.toml; every setting's results to results/tune.csv.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time
from pathlib import Path

import pandas as pd

from lab.server import ExperimentConfig, evaluate
from lab.server.fsio import atomic_write_text
from lab.server.planners import PlannerFile, planner_text
from lab.sim import World
from lab.sim.dwa import DWAParams

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
RESULTS = HERE / "results"
PLANNER_FILE = REPO / "lab" / "policies" / "dwa.toml"
TUNE_SEED = 4242
EPISODES_PER_WORLD = 12
MAX_STEPS = 400


def tune_worlds() -> dict[str, World]:
    """The training worlds, random start/goal (escape's fixed pair dropped)."""
    escape = dataclasses.replace(World.preset("escape"), start=None, goal=None)
    return {
        "empty": World.preset("empty"),
        "cluttered": World.preset("cluttered"),
        "escape": escape,
        "moving": World.preset("moving"),
        "random": World.preset("random"),
    }


GRID = {
    "acc_w": (3.2, 56.8),  # TurtleBot3's limit; the sim's (none: any ω in one period)
    "w_heading": (0.25, 0.5, 1.0),
    "w_clearance": (0.15, 0.5),
}


def config() -> ExperimentConfig:
    """The env the planner drives in: the defaults (burger, 36 beams, observation v2)."""
    return ExperimentConfig.from_dict({"world": {"preset": "random"}})


def score(params: DWAParams, cfg: ExperimentConfig) -> dict[str, float]:
    """Success and SPL per training world, and their means."""
    file = PlannerFile("dwa", params, cfg, "")
    policy = file.policy()
    run_cfg = cfg.with_overrides({"env.max_episode_steps": MAX_STEPS})
    out: dict[str, float] = {}
    for name, world in tune_worlds().items():
        res = evaluate(
            policy,
            world,
            episodes=EPISODES_PER_WORLD,
            seed=TUNE_SEED,
            config=run_cfg,
            num_envs=EPISODES_PER_WORLD,
        )
        out[f"{name}_success"] = res.success_rate
        out[f"{name}_collision"] = res.collision_rate
        out[f"{name}_spl"] = res.spl
    names = tune_worlds()
    out["success"] = sum(out[f"{n}_success"] for n in names) / len(names)
    out["spl"] = sum(out[f"{n}_spl"] for n in names) / len(names)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--rewrite", action="store_true", help="only rewrite dwa.toml from results/tune.csv"
    )
    if parser.parse_args().rewrite:
        rewrite()
        return
    cfg = config()
    rows = []
    keys = list(GRID)
    for values in itertools.product(*GRID.values()):
        params = DWAParams(**dict(zip(keys, values, strict=True)))
        start = time.perf_counter()
        row = {**dict(zip(keys, values, strict=True)), **score(params, cfg)}
        row["wall_s"] = round(time.perf_counter() - start, 1)
        rows.append(row)
        print(", ".join(f"{k} {v:.3g}" for k, v in row.items()), flush=True)
    table = pd.DataFrame(rows).sort_values(["success", "spl"], ascending=False)
    RESULTS.mkdir(parents=True, exist_ok=True)
    table.to_csv(RESULTS / "tune.csv", index=False, float_format="%.4f")
    write_best(table.iloc[0], cfg)


def write_best(best: pd.Series, cfg: ExperimentConfig) -> None:
    """Write the best grid row's parameters as lab/policies/dwa.toml."""
    params = DWAParams(**{k: float(best[k]) for k in GRID})
    planner = PlannerFile("dwa", params, cfg, "experiments/dwa/tune.py")
    comment = (
        "The Dynamic Window Approach (lab.sim.dwa), shipped as the policy named DWA.\n"
        "w_heading, w_clearance and acc_w chosen by experiments/dwa/tune.py on training worlds\n"
        f"(results: experiments/dwa/results/tune.csv; mean success {best['success']:.3f},\n"
        f"SPL {best['spl']:.3f} over {', '.join(tune_worlds())}); the rest: DWAParams defaults."
    )
    atomic_write_text(PLANNER_FILE, planner_text(planner, comment))
    print(f"best: {params}\nwrote {PLANNER_FILE}")


def rewrite() -> None:
    """lab/policies/dwa.toml again from results/tune.csv's best row (no grid run)."""
    table = pd.read_csv(RESULTS / "tune.csv").sort_values(["success", "spl"], ascending=False)
    write_best(table.iloc[0], config())


if __name__ == "__main__":
    main()
