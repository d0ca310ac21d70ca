"""Resumable baseline sweep: ``python -m experiments.baselines.run [--groups ...] [--jobs N]``.

Runs every (cell, library, seed) whose CSV is missing under ``--out``, in up to ``--jobs``
parallel processes (default: the number of CPU cores), then writes the summary table and the
learning-curve PNGs (``experiments.baselines.summary``). Interrupt it at any time: finished
runs are kept, unfinished ones start over next time.
"""

from __future__ import annotations

import argparse
import logging
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from gymnasium.vector import AutoresetMode

from experiments.baselines.cells import CELLS, GROUPS, Cell
from experiments.baselines.summary import write_summary
from experiments.baselines.train import train

log = logging.getLogger("baselines")
RESULTS = Path(__file__).parent / "results"


def run_path(out: Path, env: str, algo: str, lib: str, seed: int) -> Path:
    return out / env / algo / f"{lib}_seed{seed}.csv"


def train_if_missing(cell: Cell, lib: str, seed: int, path: Path, autoreset: AutoresetMode) -> Path:
    """Train unless the run finished meanwhile (e.g. in a second sweep started alongside)."""
    return path if path.exists() else train(cell, lib, seed, path, autoreset)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--groups", nargs="+", default=["pendulum", "inverted_pendulum"], choices=sorted(GROUPS)
    )
    p.add_argument("--envs", nargs="+", help="only these env ids of the groups (e.g. Hopper-v5)")
    p.add_argument("--algos", nargs="+", default=["sac", "td3", "ddpg", "ppo"])
    p.add_argument("--libs", nargs="+", default=["lab", "sb3"], choices=["lab", "sb3"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument(
        "--autoreset",
        choices=[m.value for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)],
        default=AutoresetMode.NEXT_STEP.value,
        help="lab's vector env autoreset mode (default Gymnasium's NextStep; SB3 resets "
        "within the step either way); a side experiment, write it to its own --out",
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    envs = [e for g in args.groups for e in GROUPS[g]]
    if args.envs:
        unknown = sorted(set(args.envs) - set(envs))
        if unknown:
            p.error(f"--envs: {unknown} not in the groups {args.groups}; choose from {envs}")
        envs = args.envs
    todo = [
        (cell, lib, seed, run_path(args.out, cell.env, cell.algo, lib, seed))
        for cell in CELLS
        if cell.env in envs and cell.algo in args.algos
        for seed in args.seeds
        for lib in args.libs
    ]
    todo = [t for t in todo if not t[3].exists()]
    log.info("%d runs to do", len(todo))
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {
            pool.submit(
                train_if_missing, cell, lib, seed, path, AutoresetMode(args.autoreset)
            ): path
            for cell, lib, seed, path in todo
        }
        for future in as_completed(futures):
            try:
                log.info("finished %s", future.result())
            except Exception:
                log.exception("failed %s", futures[future])
    write_summary(args.out)


if __name__ == "__main__":
    main()
