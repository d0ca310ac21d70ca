"""Summarise finished baseline runs: a table (IQM with 95 % bootstrap CI) and learning curves.

The score of a run is its final deterministic evaluation return (mean of 10 episodes). Per
cell, the seeds' scores are aggregated with the interquartile mean and a 95 % stratified
bootstrap confidence interval (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice"; with one task per cell the only stratum is the cell). Writes ``summary.md``,
``summary.csv`` and ``curves_<env>.png`` into the results folder.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from experiments.baselines.cells import CELLS


def iqm(x: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (floor(n/4) dropped at each end)."""
    x = np.sort(np.asarray(x, dtype=float))
    k = len(x) // 4
    return float(x[k : len(x) - k].mean())


def stratified_bootstrap_ci(
    strata: list[np.ndarray], reps: int = 2000, alpha: float = 0.05, seed: int = 0
) -> tuple[float, float]:
    """Percentile CI of the IQM of all scores, resampling runs within each stratum (task)."""
    rng = np.random.default_rng(seed)
    stats = np.empty(reps)
    for r in range(reps):
        sample = [s[rng.integers(0, len(s), len(s))] for s in strata]
        stats[r] = iqm(np.concatenate(sample))
    return float(np.quantile(stats, alpha / 2)), float(np.quantile(stats, 1 - alpha / 2))


def read_curve(path: Path) -> np.ndarray:
    """Rows (step, mean_return, std_return, wall_s) as a float array."""
    with path.open() as f:
        rows = list(csv.reader(f))[1:]
    return np.array(rows, dtype=float).reshape(-1, 4)


def _cell_runs(out: Path, env: str, algo: str, lib: str) -> list[np.ndarray]:
    return [read_curve(p) for p in sorted((out / env / algo).glob(f"{lib}_seed*.csv"))]


def _score(runs: list[np.ndarray]) -> str:
    if not runs:
        return "not run"
    finals = np.array([r[-1, 1] for r in runs])
    lo, hi = stratified_bootstrap_ci([finals])
    return f"{iqm(finals):.0f} [{lo:.0f}, {hi:.0f}] (n={len(finals)})"


def write_summary(out: Path) -> Path:
    """Write the table and curves for every cell with at least one finished run."""
    lines = [
        "| env | algo | steps | lab.algos IQM [95% CI] | SB3 IQM [95% CI] | lab / SB3 wall s |",
        "|---|---|---|---|---|---|",
    ]
    rows = []
    for cell in CELLS:
        lab, sb3 = (_cell_runs(out, cell.env, cell.algo, lib) for lib in ("lab", "sb3"))
        if not lab and not sb3:
            continue
        wall = " / ".join(
            f"{np.mean([r[-1, 3] for r in runs]):.0f}" if runs else "-" for runs in (lab, sb3)
        )
        lines.append(
            f"| {cell.env} | {cell.algo} | {cell.steps} | {_score(lab)} | {_score(sb3)} | {wall} |"
        )
        rows.append([cell.env, cell.algo, cell.steps, _score(lab), _score(sb3), wall])
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    with (out / "summary.csv").open("w", newline="") as f:
        csv.writer(f).writerows([["env", "algo", "steps", "lab", "sb3", "wall_s"], *rows])
    for env in sorted({c.env for c in CELLS}):
        _plot_env(out, env)
    return out / "summary.md"


def _plot_env(out: Path, env: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = [c.algo for c in CELLS if c.env == env and (out / env / c.algo).is_dir()]
    if not algos:
        return
    fig, axes = plt.subplots(1, len(algos), figsize=(4 * len(algos), 3.2), squeeze=False)
    for ax, algo in zip(axes[0], algos, strict=True):
        for lib, color in (("lab", "tab:blue"), ("sb3", "tab:orange")):
            runs = _cell_runs(out, env, algo, lib)
            if not runs:
                continue
            n = min(len(r) for r in runs)
            steps = runs[0][:n, 0]
            curves = np.stack([r[:n, 1] for r in runs])
            ax.plot(steps, curves.mean(0), color=color, label=f"{lib} ({len(runs)} seeds)")
            ax.fill_between(steps, curves.min(0), curves.max(0), color=color, alpha=0.2)
        ax.set_title(f"{env} {algo}")
        ax.set_xlabel("env steps")
        if ax.lines:
            ax.legend(fontsize=8)
    axes[0][0].set_ylabel("deterministic eval return")
    fig.tight_layout()
    fig.savefig(out / f"curves_{env}.png", dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    print(write_summary(Path(__file__).parent / "results").read_text())
