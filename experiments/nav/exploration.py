"""Summarise recipe-search runs: success against env steps and wall-clock.

    .venv/bin/python -m experiments.nav.exploration --runs-dir runs/x   # cluttered
    .venv/bin/python -m experiments.nav.exploration --runs-dir runs/escape_x \
        -o escape_exploration.csv

One line per run in the folder: algorithm, envs, network, reward, steps done, training
wall-clock (train.csv `time_s`, which excludes pauses), throughput, the best and the last
evaluation (the run's eval episodes on the engine's eval set, seed 10000), and the first step
and wall-clock second at which the evaluation success rate reached 0.8 and 0.9. Writes
results/exploration.csv (or ``-o``). These are single-seed searches, not the seeded comparison.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from lab.server import list_runs

RESULTS = Path(__file__).resolve().parent / "results"
THRESHOLDS = (0.8, 0.9)


def _first_reach(evals: pd.DataFrame, train: pd.DataFrame, level: float) -> tuple[int, float]:
    hit = evals[evals["success_rate"] >= level]
    if hit.empty or train.empty:
        return -1, float("nan")
    step = int(hit["step"].iloc[0])
    wall = float(np.interp(step, train["step"].to_numpy(float), train["time_s"].to_numpy(float)))
    return step, round(wall, 1)


def summarise(runs_dir: str) -> pd.DataFrame:
    """One row per run of `runs_dir` (see the module docstring)."""
    rows = []
    for run in list_runs(runs_dir):
        cfg, ev, tr = run.config, run.evals(), run.train_log()
        if ev.empty or tr.empty:
            continue
        hp = cfg.algo.hparams
        row = {
            "run": run.id,
            "algo": cfg.algo.name,
            "num_envs": cfg.train.num_envs,
            "hidden": "x".join(str(h) for h in hp.get("hidden", [])) or "default",
            "reward": cfg.reward.preset,
            "steps": int(tr["step"].iloc[-1]),
            "wall_s": round(float(tr["time_s"].iloc[-1]), 1),
            "steps_per_s": round(float(tr["step"].iloc[-1] / tr["time_s"].iloc[-1]), 1),
            "best_success": float(ev["success_rate"].max()),
            "best_step": int(ev.loc[ev["success_rate"].idxmax(), "step"]),
            "last_success": float(ev["success_rate"].iloc[-1]),
        }
        for level in THRESHOLDS:
            step, wall = _first_reach(ev, tr, level)
            row[f"step_to_{level}"] = step
            row[f"wall_s_to_{level}"] = wall
        rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs-dir", default="runs/x")
    parser.add_argument("-o", "--output", default="exploration.csv", help="file in results/")
    args = parser.parse_args()
    table = summarise(args.runs_dir)
    RESULTS.mkdir(parents=True, exist_ok=True)
    table.to_csv(RESULTS / args.output, index=False)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
