"""Learning curves: episodic return and evaluation success rate against steps, one line per
group (mean across its seeds) with a 95% confidence band (normal approximation across seeds).
Runs on a Gymnasium env have no success rate: they appear in the return panel only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from lab.server.runs import Run, find_runs

_GRID = 100


def mean_band(curves: list[pd.Series], grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and 95% half-width of step-indexed curves interpolated onto `grid` (also the
    lab's group curves: one formula for both)."""
    ys = np.stack([np.interp(grid, c.index.to_numpy(float), c.to_numpy(float)) for c in curves])
    mean = ys.mean(axis=0)
    if len(curves) < 2:
        return mean, np.zeros_like(mean)
    return mean, 1.96 * ys.std(axis=0, ddof=1) / np.sqrt(len(curves))


def _return_curve(run: Run) -> pd.Series | None:
    ep = run.episodes()
    if ep.empty:
        return None
    window = max(1, min(50, len(ep) // 10))
    smooth = ep["return"].rolling(window, min_periods=1).mean()
    return pd.Series(smooth.to_numpy(), index=ep["step"].to_numpy()).groupby(level=0).last()


def _success_curve(run: Run) -> pd.Series | None:
    """Eval success rate by step; None without evaluations that have one (a Gymnasium env's
    are NaN: its line is left out and the panel may stay empty)."""
    ev = run.evals().dropna(subset=["success_rate"])
    if ev.empty:
        return None
    return pd.Series(ev["success_rate"].to_numpy(), index=ev["step"].to_numpy())


def _png_path(out: str | Path) -> Path:
    """The file savefig writes: without a suffix it appends ".png", so name that file."""
    out = Path(out)
    return out if out.suffix else out.with_name(out.name + ".png")


def plot_runs(specs: list[str | Path], out: str | Path, runs_dir: str | Path = "runs") -> Path:
    """Draw return and success-rate curves for each run or group in `specs` into `out` (PNG);
    returns the path written (`out`, plus ".png" when it has no suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not specs:
        raise ValueError("give at least one run or group to plot")
    groups = [(str(Path(s).name), find_runs(s, runs_dir)) for s in specs]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    panels = [
        (axes[0], _return_curve, "episodic return"),
        (axes[1], _success_curve, "eval success rate"),
    ]
    drew = False
    for label, runs in groups:
        for ax, curve_of, _ in panels:
            curves = [c for c in (curve_of(r) for r in runs) if c is not None and len(c) > 0]
            if not curves:
                continue
            hi = min(c.index.max() for c in curves)
            lo = max(c.index.min() for c in curves)
            grid = np.linspace(lo, hi, _GRID) if hi > lo else np.array([hi])
            mean, half = mean_band(curves, grid)
            line = ax.plot(
                grid, mean, label=f"{label} (n={len(curves)})", marker="" if len(grid) > 1 else "o"
            )
            ax.fill_between(grid, mean - half, mean + half, alpha=0.2, color=line[0].get_color())
            drew = True
    if not drew:
        plt.close(fig)
        raise ValueError("nothing to plot: the runs have no episodes or evaluations yet")
    for ax, _, title in panels:
        ax.set_xlabel("env steps")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize="small")
        else:  # e.g. the success panel of Gymnasium env runs
            ax.text(0.5, 0.5, "nothing to show", ha="center", va="center", transform=ax.transAxes)
    axes[1].set_ylim(-0.02, 1.02)
    out = _png_path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
