"""A run folder brought back to its latest checkpoint before a resume (lab.server.training).

A run killed at any moment — kill -9 included — leaves metric rows and checkpoints past the
checkpoint it will resume from, and maybe half-written temporary files. `rewind` removes all of
that, so the resumed run appends exactly the rows it would have written had it never stopped:
no duplicated or missing steps.
"""

from __future__ import annotations

import logging
from typing import Any

from lab.server.checkpoint import load_checkpoint
from lab.server.fsio import atomic_copy, remove_temp_files
from lab.server.metrics_io import truncate_after
from lab.server.runs import Run

log = logging.getLogger(__name__)


def latest_checkpoint(run: Run) -> dict[str, Any] | None:
    """The newest checkpoint of ``run`` that loads (an unreadable one is skipped with a
    warning: a checkpoint written when the machine died), or None."""
    for _, path in reversed(run.checkpoints()):
        try:
            return load_checkpoint(path)
        except ValueError as err:
            log.warning("skipping unreadable checkpoint %s: %s", path, err)
    return None


def rewind(run: Run, step: int, ckpt: dict[str, Any] | None) -> None:
    """Make ``run``'s folder consistent with ``step`` (the checkpoint ``ckpt``, or 0 and None
    for a fresh start): metric rows after it, later checkpoints and temporary files removed,
    ``best.pt`` the copy of the checkpoint that was best at ``step``."""
    remove_temp_files(run.path)
    remove_temp_files(run.checkpoint_dir)
    for name in ("episodes", "evals", "train"):
        truncate_after(run.path / f"{name}.csv", step)
    for s, path in run.checkpoints():
        if s > step:
            path.unlink()
    best_path = run.checkpoint_dir / "best.pt"
    best = ckpt["best"] if ckpt else None
    if best is None:
        best_path.unlink(missing_ok=True)
    else:
        atomic_copy(run.checkpoint_dir / f"step_{int(best['step'])}.pt", best_path)
