"""The last frame of a policy's first failed held-out episodes on one set, as one PNG grid.

    nice -n 19 .venv/bin/python -m experiments.generalist.pilots.failures generalist rooms \\
        experiments/generalist/results/pilots/rooms_failures.png

Each tile is the final frame of `lab render POLICY --eval-set SET --first K` for one of the
first ``--tiles`` episodes (of the table's 200, `experiments.generalist.gifs.outcomes`) the
policy does not finish: its path, the LiDAR rays at the end, the goal. Prints every failed
episode and its outcome.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import imageio.v2 as imageio
import numpy as np

from experiments.generalist.gifs import GIF, outcomes
from lab.server.policies import resolve_policy
from lab.server.render import render_episodes

COLUMNS = 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("policy", help="a shipped policy's name or a checkpoint path")
    parser.add_argument("set", help="a held-out set (lab.server.eval_sets)")
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--tiles", type=int, default=8, help="failed episodes drawn (default 8)")
    args = parser.parse_args()
    ends = outcomes(args.policy, args.set)
    failed = [i for i, end in enumerate(ends) if end != "goal"]
    print(f"{len(failed)} of {len(ends)} failed:", ", ".join(f"{i} {ends[i]}" for i in failed))
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in failed[: args.tiles]:
            gif = Path(tmp) / f"{k}.gif"
            render_episodes(resolve_policy(args.policy), gif, eval_set=args.set, first=k,
                            seed=GIF["seed"], every=8, size_px=300)  # fmt: skip
            tiles.append(np.asarray(imageio.mimread(gif)[-1])[..., :3])
    if not tiles:
        return
    h, w = max(t.shape[0] for t in tiles), max(t.shape[1] for t in tiles)
    rows = -(-len(tiles) // COLUMNS)
    grid = np.full((rows * h, COLUMNS * w, 3), 255, np.uint8)
    for n, tile in enumerate(tiles):
        r, c = divmod(n, COLUMNS)
        grid[r * h : r * h + tile.shape[0], c * w : c * w + tile.shape[1]] = tile
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, grid)


if __name__ == "__main__":
    main()
