"""The checkpoint slider: its value is the step, its tick marks name checkpoint steps without
running into each other, and it follows a run as it grows."""

from __future__ import annotations

import itertools
import shutil

import pytest

from lab.server import Run
from lab.ui.app import LabApp
from lab.ui.checkpoint_slider import MAX_MARKS, MIN_MARK_GAP, mark_steps, nearest, step_label


def marks(app: LabApp) -> list[tuple[float, str]] | None:
    got = app.policy.slider._marks  # the prop viser sends to the browser
    return None if got is None else [(m.value, m.label) for m in got]


def test_slider_marks_label_steps_and_follow_new_checkpoints(
    growing: tuple[LabApp, Run],
) -> None:
    app, run = growing
    assert marks(app) is None and app.policy.slider.disabled  # the shipped policy
    app.training.runs.value = run.id
    assert marks(app) == [(200, "200"), (400, "400"), (600, "600")]  # 300: too close to 200
    assert app.policy.slider.value == 600 and app.policy.slider.max == 600

    newest = run.latest_checkpoint()
    for step in range(20_000, 200_001, 20_000):  # training goes on: ten more checkpoints
        shutil.copy(newest, run.checkpoint_dir / f"step_{step}.pt")
    app.policy.poll()
    steps = [s for s, _ in run.checkpoints()]
    got = marks(app)
    assert got is not None and 2 <= len(got) <= MAX_MARKS
    assert got[0] == (200, "200") and got[-1] == (200_000, "200k")
    assert all(int(v) in steps and label == step_label(int(v)) for v, label in got)
    assert all(b[0] - a[0] >= MIN_MARK_GAP * 200_000 for a, b in itertools.pairwise(got))
    assert app.policy.slider.max == 200_000 and app.policy.slider.value == 200_000
    assert app.player.policy_name.endswith("step_200000.pt")  # "Follow latest" still works

    app.policy.slider.value = 47_000  # let go between two checkpoints: the nearest one
    assert app.player.policy_name.endswith("step_40000.pt")
    assert app.policy.slider.value == 40_000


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


def test_marks_keep_the_newest_and_their_distance() -> None:
    assert mark_steps([]) == [] and mark_steps([500]) == [500]
    assert mark_steps([2000 * k for k in range(1, 11)]) == [2000, 6000, 10000, 16000, 20000]
    # best.pt evaluations squeezed in next to regular checkpoints: still apart on the slider
    got = mark_steps([10_000, 12_000, 12_004, 20_000, 30_000, 40_000, 41_000])
    assert got[-1] == 41_000 and all(b - a >= 0.2 * 41_000 for a, b in itertools.pairwise(got))


def test_nearest_takes_the_later_on_a_tie() -> None:
    assert nearest([200, 300, 400], 0) == 0
    assert nearest([200, 300, 400], 350) == 2
    assert nearest([200, 300, 400], 1e9) == 2
