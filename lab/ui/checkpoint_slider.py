"""The "Checkpoint" slider: one stop per checkpoint of a run, its value the training step.

The slider runs from step 0 to the run's newest checkpoint, and its number box shows the step
of the checkpoint chosen (12,000), not a position in a list. Its stops are the greatest common
divisor of the checkpoint steps apart (a run that checkpoints every 2,000 steps moves in stops
of 2,000); wherever the user lets go it snaps to the nearest checkpoint. Its tick marks name up
to `MAX_MARKS` checkpoint steps ("20k"), the first and the newest always, placed at their
steps and never closer than `MIN_MARK_GAP` of the slider's width, so their labels do not run
into each other ("10k12k").

viser takes a slider's marks only when it is made (``add_slider(marks=...)``; the prop behind
them is private), so when the checkpoints change the slider is made anew in its place (same
folder, same order): public API only.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from typing import Any

import viser

MAX_MARKS = 5
MIN_MARK_GAP = 0.2  # of the slider's width between two tick labels
LABEL = "Checkpoint"


def step_label(step: int) -> str:
    """A short tick label for a training step: 600, 2.5k, 20k, 1.2M."""
    if step < 1000:
        return str(step)
    value, suffix = (step / 1e6, "M") if step >= 999_950 else (step / 1e3, "k")
    return f"{value:.1f}".removesuffix(".0") + suffix


def mark_steps(steps: Sequence[int], most: int = MAX_MARKS, gap: float = MIN_MARK_GAP) -> list[int]:
    """Up to ``most`` of ``steps`` (ascending) to label on a slider over 0..steps[-1]: the
    newest always, the first and those nearest to evenly spread steps where they keep
    ``gap`` of the slider's width from their neighbours."""
    if not steps:
        return []
    last = steps[-1]
    span = max(last, 1)
    first = steps[0]
    targets = [first + (last - first) * k / (most - 1) for k in range(most - 1)] if most > 1 else []
    kept: list[int] = []
    for target in targets:
        step = min(steps, key=lambda s: abs(s - target))
        if (not kept or step - kept[-1] >= gap * span) and last - step >= gap * span:
            kept.append(step)
    return [*kept, last]


def nearest(steps: Sequence[int], value: float) -> int:
    """The index of the step nearest ``value`` (the later one on a tie)."""
    return min(range(len(steps)), key=lambda i: (abs(steps[i] - value), -i))


class CheckpointSlider:
    """The slider over a run's checkpoint steps; ``on_choose(index)`` runs when the user
    picks one (not when the lab moves it, `point_at`)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        folder: viser.GuiFolderHandle,
        on_choose: Callable[[int], None],
        wrap: Callable[[Callable[[Any], None]], Callable[[Any], None]] = lambda f: f,
    ) -> None:
        """Made inside ``folder``'s ``with`` block (its later remakes enter it themselves);
        ``wrap`` decorates the update handler (the lab's error reporting, `guarded`)."""
        self._gui = gui
        self._folder = folder
        self._on_choose = on_choose
        self._handler = wrap(self._on_update)
        self._steps: list[int] = []
        self._syncing = False
        self.handle = self._make(0, None, remake=False)

    @property
    def step(self) -> int:
        """The step the slider shows."""
        return int(self.handle.value)

    def set_steps(self, steps: Sequence[int], at: int | None) -> None:
        """Offer ``steps`` (ascending; empty: disabled), showing step ``at`` (None: the
        newest). Remakes the slider where its marks change (module docstring)."""
        steps = list(steps)
        value = (at if at is not None else steps[-1]) if steps else 0
        if steps != self._steps:
            self._steps = steps
            old = self.handle
            self.handle = self._make(value, old.order, remake=True)
            old.remove()
        else:
            self.point_at(value)

    def point_at(self, step: int) -> None:
        """Show ``step`` without choosing it (the lab moved it)."""
        if self.handle.value != step:
            self._syncing = True
            try:
                self.handle.value = step
            finally:
                self._syncing = False

    def _make(self, value: int, order: float | None, remake: bool) -> viser.GuiSliderHandle:
        steps = self._steps
        top = max(steps[-1], 1) if steps else 1
        stop = math.gcd(*steps) if steps and steps[-1] > 0 else 1
        marks = tuple((s, step_label(s)) for s in mark_steps(steps)) or None
        with self._folder if remake else contextlib.nullcontext():
            handle = self._gui.add_slider(
                LABEL, 0, top, max(stop, 1), value, marks=marks, disabled=not steps, order=order
            )
        handle.on_update(self._handler)
        return handle

    def _on_update(self, _: Any) -> None:
        if self._syncing or not self._steps:
            return
        index = nearest(self._steps, float(self.handle.value))
        self.point_at(self._steps[index])  # snap to the checkpoint
        self._on_choose(index)
