"""A pilot's checkpoints on the generalist's three hard held-out sets, one JSON line per cell.

    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.heldout \\
        pilot3_base-s0 pilot3_base-s1 pilot3_base-s2 > results/pilots/base_300k.jsonl
    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.heldout \\
        generalist_dense-s{0..4} --steps 300000,600000,900000,1200000,1500000   # held-out curves
    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.heldout generalist generalist \\
        --sample 7 > results/pilots/sampled_actions.jsonl   # the mean action, then sampled

Each argument is a run name (its ``runs/<name>/checkpoints/best.pt``, or with ``--steps`` its
``step_<N>.pt`` for each N), a checkpoint path or a shipped policy's name; each is evaluated on
``escape``, ``moving`` and ``rooms`` (the sets the generalist misses its targets on) with the
table's 200 episodes and seed (`experiments.dwa.heldout.cell`), so a pilot's cells compare with
the table's. The last lines are the means over the arguments, per set (and per step with
``--steps``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from statistics import fmean

from experiments.dwa.heldout import cell
from experiments.nav.table import HELDOUT_EPISODES

SETS = ("escape", "moving", "rooms")
KEYS = ("success_rate", "collision_rate", "timeout_rate", "spin_rate")


def checkpoint(run: str, step: int | None) -> str:
    """``run`` itself when it names a file or a shipped policy, else its run folder's best or
    step-N checkpoint."""
    if Path(run).is_file() or (step is None and not Path("runs", run).is_dir()):
        return run
    return f"runs/{run}/checkpoints/{'best' if step is None else f'step_{step}'}.pt"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="run names or checkpoint paths")
    parser.add_argument(
        "--steps", help="comma-separated env steps: each run's step_<N>.pt instead of best.pt"
    )
    parser.add_argument(
        "--sample",
        type=int,
        metavar="SEED",
        help="the last argument samples its actions with this seed (the others take the mean)",
    )
    args = parser.parse_args()
    steps: list[int | None] = [int(s) for s in args.steps.split(",")] if args.steps else [None]
    cells: dict[tuple[int | None, str], list[dict[str, float]]] = {}
    for position, run in enumerate(args.runs):
        sample = args.sample if position == len(args.runs) - 1 else None
        for step in steps:
            for name in SETS:
                row = cell(checkpoint(run, step), name, HELDOUT_EPISODES, sample)
                kept = {key: row[key] for key in KEYS}
                cells.setdefault((step, name), []).append(kept)
                at = {} if step is None else {"step": step}
                sampled = {} if sample is None else {"sample_seed": sample}
                print(json.dumps({"run": run, **at, **sampled, "set": name, **kept}), flush=True)
    for step in steps:
        means = {
            name: {key: round(fmean(r[key] for r in cells[step, name]), 4) for key in KEYS}
            for name in SETS
        }
        at = {} if step is None else {"step": step}
        print(json.dumps({"mean_of": len(args.runs), **at, **means}))


if __name__ == "__main__":
    main()
