"""Pilot: the generalist's recipe with more, and faster, moving-obstacle episodes.

    nice -n 2 .venv/bin/python -m experiments.generalist.pilots.dense_movers \\
        experiments/generalist/generalist.toml --seeds 3 --batched \\
        --set name=pilot3_dense --set train.total_steps=300000
    nice -n 2 .venv/bin/python -m experiments.generalist.pilots.dense_movers \\
        experiments/generalist/generalist.toml --seeds 3 --batched --set name=generalist_dense &
    nice -n 2 .venv/bin/python -m experiments.generalist.pilots.dense_movers \\
        experiments/generalist/generalist.toml --seeds 2 --batched --set name=generalist_dense \\
        --set train.seed=3

`lab train` with two of `lab.sim.layouts`' module settings changed in this process (the
`mixed` generator reads them at each episode): `FAMILIES` gives the *moving* family 45 % of
the episodes instead of 30 % (scatter 5 %, walls 15 %, traps 30 %, large 5 %), and
`MOVER_SPEED` draws 0.04–0.18 m/s instead of 0.04–0.14 (the `moving` preset's movers go
0.10–0.14 m/s). The run's config cannot record either, hence this script. The result
(experiments/README.md, "The generalist"): no resolved difference at 5 seeds, so the recipe
kept its settings.
"""

from __future__ import annotations

import sys

import lab.sim.layouts as layouts
from lab.cli import main

FAMILIES = {"scatter": 0.05, "walls": 0.15, "traps": 0.3, "moving": 0.45, "large": 0.05}
MOVER_SPEED = (0.04, 0.18)

if __name__ == "__main__":
    layouts.FAMILIES = FAMILIES
    layouts.MOVER_SPEED = MOVER_SPEED
    raise SystemExit(main(["train", *sys.argv[1:]]))
