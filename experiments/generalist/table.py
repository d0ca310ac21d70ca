"""The generalist's table: every held-out set × (generalist, best specialist, DWA), 5 seeds.

    nice -n 19 .venv/bin/python -m experiments.generalist.table                 # runs/generalist-s*
    nice -n 19 .venv/bin/python -m experiments.generalist.table --group generalist --jobs 2
    .venv/bin/python -m experiments.generalist.table --markdown                 # print only
    nice -n 19 .venv/bin/python -m experiments.generalist.table --group generalist_pscan \
        --out experiments/generalist/results/previous_scan       # another group, its own folder

Each seed's ``best.pt`` (chosen during training on fresh `mixed` layouts, never on a held-out
set) is evaluated on every set of lab.server.eval_sets exactly as experiments/dwa/heldout.py
evaluates a policy (`cell`: 200 episodes reset with ``episode_seed(20260, i)``, the set's time
limit and perturbations imposed, the table's failure modes). Across seeds each metric gets its
mean and 95 % Student-t interval (experiments/nav/table.py's `aggregate`). The comparison rows
are read from experiments/dwa/results/heldout.csv (same episodes, same code): DWA, and per set
the *best specialist* — the shipped per-world policy with the highest success there (ties: SPL).

Which seed is shipped (``lab/policies/generalist.pt``) is decided without the held-out sets:
each seed's ``best.pt`` drives `SELECTION_EPISODES` fresh episodes of its training family (the
run's own config: `mixed` layouts, perturbations drawn per episode) on `SELECTION_SEED`, a stream
neither training, its model selection (10 000) nor the held-out sets (20 260) use; the highest
success (ties: SPL) is shipped.

Writes results/seeds.csv (one row per seed × set), results/table.csv (one row per set ×
policy kind) and results/table.json (both, with the training budget and wall-clock of the
seeds, read from their runs, their selection results and the seed to ship).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.dwa.heldout import RESULTS as HELDOUT_RESULTS
from experiments.dwa.heldout import cell
from experiments.nav.table import HELDOUT_EPISODES, aggregate
from lab.server import EVAL_SETS, checkpoint_config, evaluate, find_runs, load_policy

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SPECIALISTS = ("cluttered", "empty", "escape", "moving", "random")
COLUMNS = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_time_to_goal_s",
    "near_goal_fail_rate",
    "still_rate",
    "spin_rate",
)
#: the issue's targets per set: (min success, max collision); DWA must be beaten everywhere
TARGETS = {
    **{s: (0.97, 0.01) for s in ("random", "empty", "cluttered", "escape", "moving")},
    **{s: (0.95, None) for s in ("rooms", "large", "lidar_noise", "speed_error")},
}
COMMAND = "nice -n 19 .venv/bin/python -m experiments.generalist.table"
SELECTION_EPISODES = 1000
SELECTION_SEED = 424_242


def _cell(args: tuple[str, str, int]) -> dict[str, Any]:
    return cell(*args)


def evaluate_seeds(checkpoints: dict[str, Path], episodes: int, jobs: int) -> pd.DataFrame:
    """Every (seed's checkpoint, set) cell, ``jobs`` at a time; one row each."""
    work = [(str(path), name, episodes) for path in checkpoints.values() for name in EVAL_SETS]
    seed_of = {str(path): seed for seed, path in checkpoints.items()}
    with ProcessPoolExecutor(jobs) as pool:
        rows = list(pool.map(_cell, work))
    for row in rows:
        row["seed_run"] = seed_of[row["policy"]]
    return pd.DataFrame(rows)


def comparison(heldout: pd.DataFrame, set_name: str) -> list[dict[str, Any]]:
    """DWA's row and the best specialist's on ``set_name`` from heldout.csv."""
    rows = heldout[heldout["set"] == set_name]
    out = []
    special = rows[rows["policy"].isin(SPECIALISTS)]
    if not special.empty:
        best = special.sort_values(["success_rate", "spl"], ascending=False).iloc[0]
        out.append({"kind": "best specialist", "policy": best["policy"], **_metrics(best)})
    dwa = rows[rows["policy"] == "DWA"]
    if not dwa.empty:
        out.append({"kind": "DWA", "policy": "DWA", **_metrics(dwa.iloc[0])})
    return out


def _metrics(row: pd.Series) -> dict[str, Any]:
    return {c: float(row[c]) for c in COLUMNS}


def beats(ours: dict[str, Any], dwa: dict[str, Any]) -> bool:
    """Above DWA on success and on SPL; where DWA succeeds every time, nothing can succeed
    more often, and reaching every goal too (with the higher SPL) is what counts as above."""
    success = ours["success_rate"] > dwa["success_rate"] or ours["success_rate"] == 1.0
    return success and ours["spl"] > dwa["spl"]


def summarise(seeds: pd.DataFrame, heldout: pd.DataFrame) -> pd.DataFrame:
    """One row per set × kind: the generalist's means and intervals, then its comparisons and
    whether the targets are met."""
    lines = []
    for set_name in EVAL_SETS:
        per_seed = seeds[seeds["set"] == set_name].to_dict(orient="records")
        agg = aggregate(per_seed)
        line: dict[str, Any] = {"set": set_name, "kind": "generalist", "policy": "generalist"}
        for key in COLUMNS:
            line[key] = round(agg[key]["mean"], 4)
            ci = agg[key]["ci95"]
            line[f"{key}_ci95"] = None if ci is None else round(ci, 4)
        line["seeds"] = agg["success_rate"]["n"]
        others = comparison(heldout, set_name)
        dwa = next((o for o in others if o["kind"] == "DWA"), None)
        low, high = TARGETS[set_name]
        line["meets_target"] = bool(
            line["success_rate"] >= low
            and (high is None or line["collision_rate"] <= high)
            and (dwa is None or beats(line, dwa))
        )
        lines.append(line)
        lines.extend({"set": set_name, **o} for o in others)
    return pd.DataFrame(lines)


def _value(row: dict[str, Any], key: str) -> str:
    """A metric with its interval where it has one: rates in %, SPL to 3 places, seconds to 1."""
    v, ci = row[key], row.get(f"{key}_ci95")
    if key == "spl":
        fmt = "{:.3f}"
    elif key == "mean_time_to_goal_s":
        fmt = "{:.1f}"
    else:
        fmt = "{:.1%}"
    text = fmt.format(v)
    if ci is not None and ci == ci:  # NaN: no interval
        text += " ± " + fmt.format(ci)
    return text


def markdown(table: pd.DataFrame) -> str:
    """The table as markdown: success, collision, timeout, SPL, time to goal, failure modes."""
    head = (
        "| set | policy | success | collision | timeout | SPL | time to goal (s) | "
        "near-goal fail | still | spins |"
    )
    out = [head, "|---" * 10 + "|"]
    for r in table.to_dict(orient="records"):
        name = r["policy"] if r["kind"] != "best specialist" else f"{r['policy']} (best specialist)"
        cells = " | ".join(_value(r, key) for key in COLUMNS)
        out.append(f"| {r['set']} | {name} | {cells} |")
    return "\n".join(out)


def _selection(path: Path) -> dict[str, float]:
    cfg = checkpoint_config(path)
    result = evaluate(
        load_policy(path), episodes=SELECTION_EPISODES, seed=SELECTION_SEED, config=cfg
    )
    return {"success_rate": result.success_rate, "spl": result.spl}


def training_budget(runs: list[Any], jobs: int) -> dict[str, Any]:
    """Each seed's training steps and wall-clock (its train.csv's last row, evaluations
    included), its best model-selection evaluation, and its ``best.pt`` on the selection
    episodes (module docstring)."""
    paths = [run.path / "checkpoints" / "best.pt" for run in runs]
    with ProcessPoolExecutor(jobs) as pool:
        selection = list(pool.map(_selection, paths))
    out = {}
    for run, chosen in zip(runs, selection, strict=True):
        log = run.train_log()
        last = log.iloc[-1] if len(log) else None
        out[run.path.name] = {
            "steps": None if last is None else int(last["step"]),
            "train_wall_s": None if last is None else float(last["time_s"]),
            "best_eval": run.best_eval(),
            "selection": chosen,
        }
    return out


def shipped_seed(training: dict[str, Any]) -> str:
    """The run whose best.pt did best on the selection episodes (success, then SPL)."""
    return max(training, key=lambda r: (training[r]["selection"]["success_rate"],
                                        training[r]["selection"]["spl"]))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--group", default="generalist", help="the seeds' run group")
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--episodes", type=int, default=HELDOUT_EPISODES)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for the three files")
    parser.add_argument("--markdown", action="store_true", help="print OUT/table.csv only")
    args = parser.parse_args()
    out = args.out
    if args.markdown:
        print(markdown(pd.read_csv(out / "table.csv")))
        return
    runs = find_runs(args.group, args.runs_dir)
    checkpoints = {run.path.name: run.path / "checkpoints" / "best.pt" for run in runs}
    seeds = evaluate_seeds(checkpoints, args.episodes, args.jobs)
    heldout = pd.read_csv(HELDOUT_RESULTS / "heldout.csv")
    table = summarise(seeds, heldout)
    out.mkdir(parents=True, exist_ok=True)
    seeds.to_csv(out / "seeds.csv", index=False, float_format="%.4f")
    table.to_csv(out / "table.csv", index=False, float_format="%.4f")
    training = training_budget(runs, args.jobs)
    ship = shipped_seed(training)
    command = " ".join([COMMAND, *sys.argv[1:]])
    meta = {"command": command, "group": args.group, "training": training, "shipped_seed": ship}
    payload = {**meta, "table": table.to_dict(orient="records")}
    (out / "table.json").write_text(json.dumps(payload, indent=1, default=str) + "\n")
    print(markdown(table))
    print(
        f"ship: python -m experiments.nav.ship {args.runs_dir}/{ship}/checkpoints/best.pt "
        "generalist --row random --default generalist"
    )


if __name__ == "__main__":
    main()
