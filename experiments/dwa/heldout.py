"""Every held-out set (lab.server.eval_sets) × policies: the navigation table's metrics.

    nice -n 19 .venv/bin/python -m experiments.dwa.heldout            # DWA and the shipped policies
    nice -n 19 .venv/bin/python -m experiments.dwa.heldout --policies DWA --sets rooms large

Each (policy, set) cell is `HELDOUT_EPISODES` episodes reset with ``episode_seed(20260, i)``
(the navigation table's held-out seed, experiments/nav/table.py) in the set's worlds, with the
policy's own env settings (`checkpoint_config`: its robot, LiDAR, observation) under the set's
imposed ones (time limit, LiDAR noise, speed error). Metrics: the engine's (success /
collision / timeout, SPL, time to goal, spins) and the table's failure modes, computed from
the same episodes (``EpisodeRecord.closest``): *near-goal fail* = came within 2 × goal radius
and did not reach the goal, *still* = a timeout whose mean speed was under 10 % of v_max.

Writes results/heldout.csv (one row per policy × set; rows of a re-run replace the old ones)
and results/heldout.json (the same rows with the command's settings); ``--markdown`` prints
the CSV as the table in experiments/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED, NEAR_GOAL, STILL_SPEED
from lab.server import EVAL_SETS, checkpoint_config, eval_set, evaluate, load_policy
from lab.server.policies import resolve_policy
from lab.sim import ROBOTS

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
POLICIES = ("DWA", "generalist", "cluttered", "empty", "escape", "moving", "random")
COMMAND = "nice -n 19 .venv/bin/python -m experiments.dwa.heldout"


def cell(
    policy: str, set_name: str, episodes: int, sample_seed: int | None = None
) -> dict[str, Any]:
    """One policy on one held-out set; with ``sample_seed`` a network samples its actions
    (``load_policy(deterministic=False, seed=sample_seed)``) instead of taking the mean."""
    path = resolve_policy(policy)
    chosen = eval_set(set_name)
    cfg = chosen.configure(checkpoint_config(path))
    start = time.perf_counter()
    res = evaluate(
        load_policy(path, deterministic=sample_seed is None, seed=sample_seed or 0),
        chosen.worlds(),
        episodes=episodes,
        seed=HELDOUT_SEED,
        config=cfg,
    )
    wall = time.perf_counter() - start
    v_max, dt, radius = ROBOTS[cfg.robot.preset].v_max, cfg.env.dt, cfg.env.goal_radius
    near = sum(r.outcome != "goal" and r.closest < NEAR_GOAL * radius for r in res.records)
    still = sum(
        r.outcome == "timeout" and r.path_length < STILL_SPEED * v_max * r.length * dt
        for r in res.records
    )
    return {
        "policy": policy,
        "file": path.name,
        "set": set_name,
        **res.to_dict(),
        "spin_rate": res.spins / res.episodes,
        "near_goal_fail_rate": near / res.episodes,
        "still_rate": still / res.episodes,
        "max_episode_steps": cfg.env.max_episode_steps,
        "eval_wall_s": round(wall, 1),
    }


def markdown(table: pd.DataFrame) -> str:
    """The results as a markdown table: one row per set, the policies side by side."""
    policies = list(dict.fromkeys(table["policy"]))
    head = "| set | " + " | ".join(f"{p} success / collision / SPL" for p in policies) + " |"
    lines = [head, "|---" * (len(policies) + 1) + "|"]
    for set_name in dict.fromkeys(table["set"]):
        cells = []
        for p in policies:
            row = table[(table["policy"] == p) & (table["set"] == set_name)]
            if row.empty:
                cells.append("–")
                continue
            r = row.iloc[0]
            cells.append(f"{r['success_rate']:.1%} / {r['collision_rate']:.1%} / {r['spl']:.3f}")
        lines.append(f"| {set_name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES))
    parser.add_argument("--sets", nargs="+", default=list(EVAL_SETS), choices=list(EVAL_SETS))
    parser.add_argument("--episodes", type=int, default=HELDOUT_EPISODES)
    parser.add_argument("--markdown", action="store_true", help="print results/heldout.csv only")
    args = parser.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    csv = RESULTS / "heldout.csv"
    if args.markdown:
        print(markdown(pd.read_csv(csv)))
        return
    for policy in args.policies:
        for set_name in args.sets:
            row = cell(policy, set_name, args.episodes)
            row["load_avg"] = round(os.getloadavg()[0], 1)
            print(
                f"{policy} on {set_name}: success {row['success_rate']:.3f}, collision "
                f"{row['collision_rate']:.3f}, SPL {row['spl']:.3f} ({row['eval_wall_s']} s)",
                flush=True,
            )
            table = pd.DataFrame([row])
            if csv.is_file():
                old = pd.read_csv(csv)
                same = (old["policy"] == policy) & (old["set"] == set_name)
                table = pd.concat([old[~same], table], ignore_index=True)
            table.to_csv(csv, index=False, float_format="%.4f")
    write_json(csv)


def write_json(csv: Path) -> Path:
    """results/heldout.json: the CSV's rows (each with its episode count) and how they were
    made."""
    rows = pd.read_csv(csv).to_dict(orient="records")
    meta = {
        "command": COMMAND,
        "seed": HELDOUT_SEED,
        "sets": {n: s.description for n, s in EVAL_SETS.items()},
    }
    path = RESULTS / "heldout.json"
    path.write_text(json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    return path


if __name__ == "__main__":
    main()
