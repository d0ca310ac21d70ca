"""Bar chart of `lab bench train --seeds 5` results: aggregate env steps/s of the batched
learner (each thread count measured) beside 5 lab and 5 Stable-Baselines3 processes.

    .venv/bin/python -m experiments.throughput.plot_seeds \
        experiments/throughput/bench_seeds.json experiments/throughput/bench_seeds_bf16.json \
        -o experiments/throughput/bench_seeds.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def panel(ax: plt.Axes, rows: list[dict]) -> None:
    """One precision's rows: per (algo, hidden) a bar per batched thread count and the two
    S-process baselines, the batched bars labelled with their ratio to SB3."""
    cases = list(dict.fromkeys((r["algo"], r["hidden"]) for r in rows))
    threads = sorted({r["threads"] for r in rows})
    bars = [f"batched, {t} thread{'s' if t > 1 else ''}" for t in threads]
    bars += [f"{rows[0]['seeds']} lab processes", f"{rows[0]['seeds']} SB3 processes"]
    width = 0.8 / len(bars)
    x = np.arange(len(cases))
    for i, label in enumerate(bars):
        heights, ratios = [], []
        for case in cases:
            mine = [r for r in rows if (r["algo"], r["hidden"]) == case]
            if i < len(threads):
                row = next(r for r in mine if r["threads"] == threads[i])
                heights.append(row["lab_batched_sps"])
                ratios.append(row["ratio_sb3"])
            else:
                heights.append(mine[0]["lab_unbatched_sps" if i == len(threads) else "sb3_sps"])
        rects = ax.bar(x + (i - (len(bars) - 1) / 2) * width, heights, width, label=label)
        if ratios:
            ax.bar_label(rects, [f"{q:.1f}×" for q in ratios], fontsize=7)
    ax.set_xticks(x, [f"{a.upper()} {h}" for a, h in cases])
    ax.set_ylabel("aggregate env steps/s")
    ax.set_title(f"{rows[0]['precision']} (bars' labels: batched / SB3)")
    ax.set_ylim(top=ax.get_ylim()[1] * 1.25)  # room for the legend above the bars
    ax.legend(fontsize=7, loc="upper left", ncol=2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", help="JSON files of lab bench train --seeds")
    parser.add_argument("-o", "--output", required=True, help="PNG to write")
    args = parser.parse_args()
    tables = [json.loads(Path(p).read_text()) for p in args.results]
    fig, axes = plt.subplots(1, len(tables), figsize=(6.5 * len(tables), 4.2), squeeze=False)
    for ax, rows in zip(axes[0], tables, strict=True):
        panel(ax, rows)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)


if __name__ == "__main__":
    main()
