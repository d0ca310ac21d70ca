"""Pilot: the generalist's `mixed` family with the preset worlds among its layouts.

    nice -n 2 .venv/bin/python -m experiments.generalist.pilots.presets \\
        experiments/generalist/generalist.toml --seeds 3 --batched \\
        --set name=pilot3_presets --set train.total_steps=300000

`lab train` with `lab.sim.layouts`' ``mixed`` generator wrapped in this process: with
probability `PRESET_SHARE` an episode's layout is one of the preset worlds (`PRESETS`, drawn
uniformly: their arena and obstacles, the moving preset's movers included), otherwise a `mixed`
layout as before. Start and goal are drawn anywhere free, as for every procedural layout, so
the held-out rows of these presets (200 start/goal pairs on `episode_seed(20260, i)`) stay
episodes never trained on, as they are for the specialists trained in those worlds. `rooms`
and the 100 random layouts stay unseen. The run's config cannot record the wrapper, hence this
script.
"""

from __future__ import annotations

import sys

import numpy as np

import lab.sim.layouts as layouts
from lab.cli import main
from lab.sim.shapes import Arena, Obstacle
from lab.sim.world import World

PRESETS = ("escape", "moving", "cluttered")
PRESET_SHARE = 0.25
PRESET_WORLDS = tuple(World.resolve(name) for name in PRESETS)  # resolved once, not per episode


def with_presets(arena: Arena, rng: np.random.Generator) -> tuple[Arena, list[Obstacle]]:
    """A preset world's layout with probability `PRESET_SHARE`, else a `mixed` one."""
    if rng.uniform() < PRESET_SHARE:
        world = PRESET_WORLDS[int(rng.integers(len(PRESET_WORLDS)))]
        return world.arena, list(world.obstacles)
    return layouts.mixed_layout(arena, rng)


if __name__ == "__main__":
    layouts.GENERATORS["mixed"] = with_presets
    raise SystemExit(main(["train", *sys.argv[1:]]))
