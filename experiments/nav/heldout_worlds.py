"""Write the 100 held-out `random` layouts the unseen-worlds row is evaluated on.

    .venv/bin/python -m experiments.nav.heldout_worlds

Layout k is `World.preset("random", seed=HELDOUT_SEED + k)` (a seed fixes the layout), so
the evaluation drives exactly these obstacles (a procedural world would draw a fresh layout
every reset). Training on `random` draws its layouts from the training seeds' env RNGs, a
different stream: none of these layouts is seen in training.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from lab.sim import World

HELDOUT_SEED = 900_000
COUNT = 100
OUT = Path(__file__).resolve().parent / "eval_worlds" / "random_heldout"


def write_heldout(out: Path = OUT, count: int = COUNT, seed: int = HELDOUT_SEED) -> list[Path]:
    """Write `count` fixed layouts as world JSON files into `out`; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(count):
        world = World.preset("random", seed=seed + k)
        fixed = dataclasses.replace(world, name=f"random_heldout_{k:03d}")
        path = out / f"layout_{k:03d}.json"
        fixed.save(path)
        paths.append(path)
    return paths


if __name__ == "__main__":
    written = write_heldout()
    print(f"wrote {len(written)} layouts to {OUT}")
