"""Diagnostic pilot: do the rooms failures come from what the generalist never trained on?

    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.partitions train \\
        experiments/generalist/generalist.toml --seeds 3 --batched \\
        --set name=pilot3_partitions --set train.total_steps=300000
    nice -n 5 .venv/bin/python -m experiments.generalist.pilots.partitions heldout \\
        pilot3_partitions-s0 pilot3_partitions-s1 pilot3_partitions-s2 --steps 300000

The 900k run of experiments/README.md ("Partitions in training") is the same train command with
``--set name=pilot_partitions900k --set train.total_steps=900000`` (seeds 0–1 batched, seed 2
alone with ``--set train.seed=2``), evaluated with ``--steps 300000,600000,900000``.

The generalist's rooms failures (results/pilots/rooms_failures.png) are at walls that span the
arena with one way through, which no `mixed` layout has (its walls are at most 2.2 m, kept
clear of the arena walls). With probability `SHARE` this pilot's episodes lay out
*partitions* instead of a `mixed_presets` layout: in a 3.0–4.6 m arena, one or two parallel
walls from arena wall to arena wall, each with one gap of 0.6–1.0 m, and up to four of
`random_layout`'s circles and boxes away from them. A partition is not a room grid (no
crossing walls, no rooms, no furniture rule), but it asks for the same skill, so a policy
trained with it is no longer unseen on `rooms`: this measures where the failures come from and
is not a recipe. It patches ``lab.sim.layouts.GENERATORS`` in-process, so the held-out
sub-command needs no patch but runs under the same entry point.
"""

from __future__ import annotations

import math

import numpy as np

from experiments.generalist.pilots import extra_obs
from lab.sim import layouts
from lab.sim.shapes import Arena, Box, Circle, Obstacle, Segment

SHARE = 0.2  # of the episodes
GAP_WIDTH = (0.6, 1.0)  # m
_CLEAR = 0.35  # m between a partition and a scattered shape


def partition_layout(rng: np.random.Generator) -> tuple[Arena, list[Obstacle]]:
    """One partitions layout (module docstring)."""
    area = Arena(float(rng.uniform(*layouts.ARENA_SIDE)), float(rng.uniform(*layouts.ARENA_SIDE)))
    across = bool(rng.integers(2))  # walls at fixed x (True) or fixed y
    half_span, half_run = (area.width, area.height) if across else (area.height, area.width)
    half_span, half_run = half_span / 2, half_run / 2
    count = int(rng.integers(1, 3)) if half_span > 1.4 else 1
    cuts = sorted(float(c) for c in rng.uniform(-half_span + 0.7, half_span - 0.7, count))
    if count == 2 and cuts[1] - cuts[0] < 1.0:
        cuts = cuts[:1]
    t = float(rng.uniform(*layouts.WALL_THICKNESS))
    walls: list[Obstacle] = []
    for c in cuts:
        width = float(rng.uniform(*GAP_WIDTH))
        lo = float(rng.uniform(-half_run + 0.3, half_run - 0.3 - width))
        for a, b in ((-half_run, lo), (lo + width, half_run)):
            walls.append(Segment(c, a, c, b, t) if across else Segment(a, c, b, c, t))
    scatter = layouts.random_layout(area, rng, counts=(0, 3))

    def clear(ob: Obstacle) -> bool:
        assert isinstance(ob, Circle | Box)  # random_layout's shapes
        size = ob.radius if isinstance(ob, Circle) else math.hypot(ob.width, ob.height) / 2
        at = ob.x if across else ob.y
        return all(abs(at - c) > size + t + _CLEAR for c in cuts)

    return area, walls + [ob for ob in scatter if clear(ob)]


def install() -> None:
    """Make `SHARE` of the mixed_presets generator's layouts partitions."""
    base = layouts.GENERATORS["mixed_presets"]

    def generator(arena: Arena, rng: np.random.Generator) -> tuple[Arena, list[Obstacle]]:
        if rng.uniform() < SHARE:
            return partition_layout(rng)
        return base(arena, rng)

    layouts.GENERATORS["mixed_presets"] = generator


if __name__ == "__main__":
    extra_obs.main(install)
