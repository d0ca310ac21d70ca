"""The checkpoint slider's tick marks name checkpoint steps and follow a run as it grows."""

from __future__ import annotations

import itertools
import shutil

import pytest

from lab.server import Run
from lab.ui.app import LabApp
from lab.ui.checkpoints import mark_indices, step_label


def marks(app: LabApp) -> list[tuple[float, str]] | None:
    got = app.policy.slider._marks  # the prop viser sends to the browser
    return None if got is None else [(m.value, m.label) for m in got]


def test_slider_marks_label_steps_and_follow_new_checkpoints(
    growing: tuple[LabApp, Run],
) -> None:
    app, run = growing
    assert marks(app) is None  # the shipped policy: no checkpoints, no marks
    app.training.runs.value = run.id
    assert marks(app) == [(0, "200"), (1, "300"), (2, "400"), (3, "600")]

    newest = run.latest_checkpoint()
    for step in range(20_000, 200_001, 20_000):  # training goes on: ten more checkpoints
        shutil.copy(newest, run.checkpoint_dir / f"step_{step}.pt")
    app.policy.poll()
    steps = [s for s, _ in run.checkpoints()]
    got = marks(app)
    assert got is not None and 2 <= len(got) <= 6
    assert got[0] == (0, "200") and got[-1] == (len(steps) - 1, "200k")
    assert all(label == step_label(steps[int(v)]) for v, label in got)
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(got)]
    assert max(gaps) - min(gaps) <= 1  # evenly spread
    assert app.policy.slider.max == len(steps) - 1
    assert app.player.policy_name.endswith("step_200000.pt")  # "Follow latest" still works


@pytest.mark.parametrize(
    ("step", "label"),
    [
        (0, "0"),
        (600, "600"),
        (2_500, "2.5k"),
        (20_000, "20k"),
        (12_345, "12.3k"),
        (999_999, "1M"),
        (1_250_000, "1.2M"),
    ],
)
def test_step_labels_are_short(step: int, label: str) -> None:
    assert step_label(step) == label


def test_mark_indices_keep_first_and_last() -> None:
    assert mark_indices(0) == [] and mark_indices(1) == [0] and mark_indices(4) == [0, 1, 2, 3]
    assert mark_indices(14) == [0, 3, 5, 8, 10, 13]
