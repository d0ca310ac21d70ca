"""Markdown tables for experiments/README.md from results/table.csv (no hand-copied numbers).

.venv/bin/python -m experiments.nav.report
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

RESULTS = Path(__file__).resolve().parent / "results"


def _cell(row: pd.Series, key: str, pct: bool = True, digits: int = 1) -> str:
    value = row.get(key)
    if value is None or pd.isna(value):
        return "–"
    half = row.get(f"{key}_ci95")
    scale = 100.0 if pct else 1.0
    text = f"{value * scale:.{digits}f}"
    if half is not None and not pd.isna(half):
        text += f" ± {half * scale:.{digits}f}"
    return text + ("%" if pct else "")


def markdown(table: pd.DataFrame) -> str:
    """The README table: one line per evaluated group."""
    head = (
        "| group | held-out set | seeds | success | collision | timeout | SPL "
        "| time to goal (s) | spins | near-goal fail | still | train wall-clock (s) | target |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for _, r in table.iterrows():
        lines.append(
            f"| {r['group']} | {r['row']}, {int(r['episodes'])} ep | {int(r['seeds'])} "
            f"| {_cell(r, 'success_rate')} | {_cell(r, 'collision_rate')} "
            f"| {_cell(r, 'timeout_rate')} | {_cell(r, 'spl', pct=False, digits=3)} "
            f"| {_cell(r, 'mean_time_to_goal_s', pct=False)} | {_cell(r, 'spin_rate')} "
            f"| {_cell(r, 'near_goal_fail_rate')} | {_cell(r, 'still_rate')} "
            f"| {_cell(r, 'train_wall_s', pct=False, digits=0)} | ≥ {r['target'] * 100:.0f}% |"
        )
    return head + "\n".join(lines) + "\n"


def exploration_markdown(table: pd.DataFrame) -> str:
    """The recipe-search table: one line per single-seed run of results/exploration.csv."""
    head = (
        "| run | algo | envs | net | reward | steps | wall s | steps/s | best eval (step) "
        "| wall s to 0.8 | wall s to 0.9 |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for _, r in table.iterrows():
        walls = [r[f"wall_s_to_{x}"] for x in (0.8, 0.9)]
        reach = ["–" if pd.isna(w) else f"{w:.0f}" for w in walls]
        lines.append(
            f"| {r['run']} | {r['algo']} | {r['num_envs']} | {r['hidden']} | {r['reward']} "
            f"| {r['steps']} | {r['wall_s']:.0f} | {r['steps_per_s']:.0f} "
            f"| {r['best_success']:.2f} ({r['best_step']}) | {reach[0]} | {reach[1]} |"
        )
    return head + "\n".join(lines) + "\n"


def main() -> None:
    print(markdown(pd.read_csv(RESULTS / "table.csv")))
    if (RESULTS / "exploration.csv").is_file():
        print(exploration_markdown(pd.read_csv(RESULTS / "exploration.csv")))


if __name__ == "__main__":
    main()
