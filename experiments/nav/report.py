"""Markdown tables and comparison charts for experiments/README.md from results/table.csv
(no hand-copied numbers).

    .venv/bin/python -m experiments.nav.report

Prints the verification table (every group not in a comparison), then one table per
comparison in ``COMPARISONS`` — the four algorithms, the reward presets, the ablations and
the update precision on `cluttered` at one budget — and draws each comparison's success
rates with their 95% intervals to ``results/compare_<name>.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

RESULTS = Path(__file__).resolve().parent / "results"
ROW_ORDER = ("empty", "cluttered", "random", "escape", "moving")  # verification table order

# comparison -> (title, [(group, label)]): SAC + `default` on `cluttered`, 120k steps, 5 seeds,
# is the common reference (`cmp_sac`); each other group changes one thing.
COMPARISONS: dict[str, tuple[str, list[tuple[str, str]]]] = {
    "algos": (
        "Algorithms (cluttered, 120k steps, default reward)",
        [("cmp_sac", "SAC"), ("cmp_td3", "TD3"), ("cmp_ddpg", "DDPG"), ("cmp_ppo", "PPO")],
    ),
    "rewards": (
        "Reward presets (cluttered, 120k steps, SAC)",
        [
            ("cmp_sac", "default"),
            ("cmp_reward_geodesic", "geodesic"),
            ("cmp_reward_progress_time", "progress_time"),
            ("cmp_reward_thesis", "thesis"),
            ("cmp_reward_cimurs", "cimurs"),
            ("cmp_reward_sparse", "sparse"),
        ],
    ),
    "ablations": (
        "Ablations of the default recipe (cluttered, 120k steps, SAC)",
        [
            ("cmp_sac", "default (all terms, previous action observed)"),
            ("cmp_no_angular", "without the angular (turning) penalty"),
            ("cmp_no_time", "without the time penalty"),
            ("cmp_no_prev_action", "without the previous action in the observation"),
        ],
    ),
    "precision": (
        "Float32 and bfloat16 updates, each group alone at 2 threads (cluttered, 120k steps, SAC)",
        [("cmp_sac_t2", "float32"), ("cmp_sac_bf16", "bfloat16 (algo.bf16)")],
    ),
}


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


def comparison_markdown(table: pd.DataFrame, name: str) -> str:
    """One comparison's table: the groups of COMPARISONS[name] that have been evaluated. A
    batched group's wall-clock is that of all its seeds together (one learner)."""
    title, groups = COMPARISONS[name]
    by_group = table.set_index("group")
    head = (
        f"**{title}** — held-out `cluttered`, 200 episodes, mean ± 95% CI over seeds\n\n"
        "| variant | group | seeds | success | collision | timeout | SPL | spins "
        "| near-goal fail | still | train wall-clock (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for group, label in groups:
        if group not in by_group.index:
            continue
        r = by_group.loc[group]
        lines.append(
            f"| {label} | {group} | {r['seeds']} | {_cell(r, 'success_rate')} "
            f"| {_cell(r, 'collision_rate')} "
            f"| {_cell(r, 'timeout_rate')} | {_cell(r, 'spl', pct=False, digits=3)} "
            f"| {_cell(r, 'spin_rate')} | {_cell(r, 'near_goal_fail_rate')} "
            f"| {_cell(r, 'still_rate')} | {_cell(r, 'train_wall_s', pct=False, digits=0)} |"
        )
    return head + "\n".join(lines) + "\n"


def comparison_chart(table: pd.DataFrame, name: str, path: Path) -> None:
    """Horizontal bars of held-out success with 95% CI whiskers, one bar per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title, groups = COMPARISONS[name]
    by_group = table.set_index("group")
    present = [(g, label) for g, label in groups if g in by_group.index]
    if not present:
        return
    means = [100 * by_group.loc[g, "success_rate"] for g, _ in present]
    halves = [100 * float(np.nan_to_num(by_group.loc[g, "success_rate_ci95"])) for g, _ in present]
    fig, ax = plt.subplots(figsize=(7.5, 0.5 * len(present) + 1.2))
    y = np.arange(len(present))[::-1]
    ax.barh(y, means, xerr=halves, color="#3a76d8", ecolor="black", capsize=4)
    ax.set_yticks(y, [label for _, label in present])
    ax.set_xlim(0, 100)
    seeds = "/".join(map(str, sorted({int(by_group.loc[g, "seeds"]) for g, _ in present})))
    ax.set_xlabel(f"held-out success rate (%), mean and 95% CI over {seeds} seeds")
    ax.set_title(title, fontsize=10)
    for yi, m in zip(y, means, strict=True):
        ax.text(2, yi, f"{m:.1f}%", va="center", color="white", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    table = pd.read_csv(RESULTS / "table.csv")
    compared = {g for _, groups in COMPARISONS.values() for g, _ in groups}
    rows = table[~table["group"].isin(compared)]
    order = rows["row"].map({row: i for i, row in enumerate(ROW_ORDER)})
    print(markdown(rows.iloc[order.argsort(kind="stable")]))
    for name in COMPARISONS:
        print(comparison_markdown(table, name))
        comparison_chart(table, name, RESULTS / f"compare_{name}.png")
    if (RESULTS / "exploration.csv").is_file():
        print(exploration_markdown(pd.read_csv(RESULTS / "exploration.csv")))


if __name__ == "__main__":
    main()
