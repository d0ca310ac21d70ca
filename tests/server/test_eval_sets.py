"""The committed held-out sets (experiments/nav/eval_sets/*.json) are what the table's seeds
give: a change to the start/goal sampling, the presets or the held-out layouts that would
silently move the held-out set fails here (regenerate with `python -m experiments.nav.eval_sets`
and re-evaluate the table if the change is meant)."""

from __future__ import annotations

import json

import pytest

from experiments.nav.eval_sets import OUT, ROW_EXPERIMENTS, eval_set


@pytest.mark.parametrize("row", sorted(ROW_EXPERIMENTS))
def test_committed_eval_set_matches_the_seeded_resets(row: str) -> None:
    committed = json.loads((OUT / f"{row}.json").read_text(encoding="utf-8"))
    assert len(committed["episodes"]) == 200
    assert eval_set(row) == committed
