"""The navigation table: each row's trained seeds evaluated on its held-out set, with 95% CIs.

    .venv/bin/python -m experiments.nav.table cluttered escape --runs-dir runs
    .venv/bin/python -m experiments.nav.table --group cmp_sac --row cluttered   # any run group

For every run of a row's group (`lab train experiments/nav/<row>.toml --seeds 3` names the
group after the file), the run's `best.pt` — chosen during training on the engine's eval set
(`train.eval_seed`) — is evaluated with its deterministic policy on the row's held-out set:
`HELDOUT_EPISODES` episodes reset with `episode_seed(HELDOUT_SEED, i)`, a stream no training or
model-selection episode uses (the `random` row: the 100 unseen layouts from
`heldout_worlds.py`, two start/goal pairs each). Across seeds each metric gets its mean and a
95% Student-t interval (mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n); with one seed the interval is omitted.

Besides the engine's metrics (success / collision / timeout, SPL, time to goal, the spin
counter) each episode is classified for the failure modes in `failure_modes` below.

Writes `results/<group>.json` (per seed and aggregated) and appends/replaces the group's line
in `results/table.csv`.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from lab.server import checkpoint_config, evaluate, find_runs, load_policy
from lab.server.evaluate import episode_seed, resolve_worlds

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
HELDOUT_SEED = 20_260
HELDOUT_EPISODES = 200
NEAR_GOAL = 2.0  # × goal_radius: "came close" for the oscillating-at-the-goal failure
STILL_SPEED = 0.1  # × v_max: mean speed below this in a timed-out episode is "standing still"

# row -> (evaluation worlds, or None for the training world; target success rate)
ROWS: dict[str, tuple[str | None, float]] = {
    "empty": (None, 0.99),
    "cluttered": (None, 0.95),
    "escape": (None, 0.90),
    "random": (str(HERE / "eval_worlds" / "random_heldout"), 0.90),
    "moving": (None, 0.85),
}
METRICS = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_time_to_goal_s",
    "spin_rate",
    "near_goal_fail_rate",
    "still_rate",
    "train_wall_s",
)


@dataclass
class FailureModes:
    """Per-episode failure classification over a held-out set (rates over all episodes)."""

    near_goal_fail_rate: float
    still_rate: float


def failure_modes(policy: Any, cfg: Any, worlds: list, episodes: int, seed: int) -> FailureModes:
    """Oscillating at the goal and standing still, over the same seeded episodes as `evaluate`.

    near-goal failure: the episode came within NEAR_GOAL · goal_radius of the goal and still
    did not reach it (it dithered or circled there until the timeout, or hit something).
    standing still: a timeout whose mean speed was below STILL_SPEED · v_max.
    """
    from lab.sim import ROBOTS, NavEnv

    kwargs = cfg.env_kwargs()
    v_max = ROBOTS[cfg.robot.preset].v_max
    env = NavEnv(world=worlds[0], shortest_path=False, **kwargs)
    near = still = 0
    for i in range(episodes):
        obs, info = env.reset(
            seed=episode_seed(seed, i), options={"world": worlds[i % len(worlds)]}
        )
        closest, steps, outcome = info["distance_to_goal"], 0, None
        while outcome is None:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            steps += 1
            closest = min(closest, info["distance_to_goal"])
            if terminated or truncated:
                outcome = info["outcome"] or ("timeout" if truncated else "collision")
        if outcome != "goal" and closest < NEAR_GOAL * cfg.env.goal_radius:
            near += 1
        if outcome == "timeout" and info["path_length"] < STILL_SPEED * v_max * steps * cfg.env.dt:
            still += 1
    env.close()
    return FailureModes(near / episodes, still / episodes)


def evaluate_run(run: Any, worlds_spec: str | None, episodes: int, with_failures: bool) -> dict:
    """One seed's held-out metrics from its best checkpoint."""
    ckpt = run.best_checkpoint() or run.latest_checkpoint()
    if ckpt is None:
        raise FileNotFoundError(f"run {run.id} has no checkpoint")
    cfg = checkpoint_config(ckpt)
    worlds = resolve_worlds(worlds_spec) if worlds_spec else cfg.make_eval_worlds()
    policy = load_policy(ckpt)
    res = evaluate(policy, worlds, episodes=episodes, seed=HELDOUT_SEED, config=cfg)
    train_log = run.train_log()
    row = {
        "run": run.id,
        "seed": run.seed,
        "checkpoint": str(ckpt),
        "checkpoint_step": int(run.best_eval()["step"]) if run.best_eval() else None,
        "total_steps": int(run.status().get("step") or 0),
        "train_wall_s": float(train_log["time_s"].iloc[-1]) if not train_log.empty else None,
        **res.to_dict(),
        "spin_rate": res.spins / res.episodes,
    }
    if with_failures:
        fm = failure_modes(policy, cfg, worlds, episodes, HELDOUT_SEED)
        row.update(near_goal_fail_rate=fm.near_goal_fail_rate, still_rate=fm.still_rate)
    return row


def aggregate(per_seed: list[dict]) -> dict[str, dict[str, float | None]]:
    """Mean and 95% Student-t interval across seeds for each metric present."""
    out: dict[str, dict[str, float | None]] = {}
    for key in METRICS:
        values = [r[key] for r in per_seed if r.get(key) is not None]
        if not values:
            continue
        arr = np.asarray(values, dtype=float)
        mean = float(arr.mean())
        half = None
        if len(arr) > 1:
            half = float(stats.t.ppf(0.975, len(arr) - 1) * arr.std(ddof=1) / math.sqrt(len(arr)))
        out[key] = {"mean": mean, "ci95": half, "n": len(arr)}
    return out


def table_row(group: str, row: str, agg: dict, target: float, episodes: int) -> dict[str, Any]:
    """One line of results/table.csv."""
    line: dict[str, Any] = {"group": group, "row": row, "target": target, "episodes": episodes}
    for key, v in agg.items():
        line[key] = round(v["mean"], 4)
        line[f"{key}_ci95"] = None if v["ci95"] is None else round(v["ci95"], 4)
    line["seeds"] = agg["success_rate"]["n"]
    return line


def run_group(group: str, row: str, runs_dir: str, episodes: int, failures: bool) -> dict:
    """Evaluate every run of `group` on `row`'s held-out set; write its JSON and table line."""
    worlds_spec, target = ROWS[row]
    runs = find_runs(group, runs_dir)
    per_seed = [evaluate_run(r, worlds_spec, episodes, failures) for r in runs]
    agg = aggregate(per_seed)
    result = {
        "group": group,
        "row": row,
        "target_success": target,
        "heldout": {
            "seed": HELDOUT_SEED,
            "episodes": episodes,
            "worlds": worlds_spec or "the training world",
        },
        "per_seed": per_seed,
        "aggregate": agg,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{group}.json").write_text(json.dumps(result, indent=1) + "\n")
    _replace_line(RESULTS / "table.csv", table_row(group, row, agg, target, episodes))
    return result


def _replace_line(table_path: Path, row: dict[str, Any]) -> None:
    """Put the group's line into the table, replacing its old one, under an exclusive lock so
    that groups evaluated side by side (experiments/nav/compare.sh) do not lose each other's."""
    with open(table_path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        line = pd.DataFrame([row])
        if table_path.is_file():
            old = pd.read_csv(table_path)
            line = pd.concat([old[old["group"] != row["group"]], line], ignore_index=True)
        line.to_csv(table_path, index=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rows", nargs="*", help="rows to evaluate (group = row name)")
    parser.add_argument("--group", help="evaluate this run group instead (with --row)")
    parser.add_argument("--row", help="the row whose held-out set --group is evaluated on")
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--episodes", type=int, default=HELDOUT_EPISODES)
    parser.add_argument("--no-failures", action="store_true", help="skip the failure-mode pass")
    args = parser.parse_args()
    jobs = [(r, r) for r in args.rows]
    if args.group:
        jobs.append((args.group, args.row or "cluttered"))
    for group, row in jobs:
        res = run_group(group, row, args.runs_dir, args.episodes, not args.no_failures)
        agg = res["aggregate"]
        summary = ", ".join(
            f"{k} {v['mean']:.3f}" + ("" if v["ci95"] is None else f" ± {v['ci95']:.3f}")
            for k, v in agg.items()
        )
        print(f"{group} ({row}, {agg['success_rate']['n']} seeds): {summary}")


if __name__ == "__main__":
    main()
