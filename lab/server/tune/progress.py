"""How far a `lab tune` command has got, read from the study's storage.

Progress is computed from the trials in the storage, not from in-process counters, so it is
the same whether the trials ran in this process, in `--jobs` worker processes or partly on
other machines: this command's trials are the ones carrying its session id, the best value
is the study's. The CLI renders a `StudyProgress` as a progress bar; the library logs it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import optuna
from optuna.trial import FrozenTrial, TrialState


@dataclass(frozen=True)
class StudyProgress:
    """A snapshot: this command's trials by state, the study's size and best, an ETA."""

    study: str
    target: int  # trials this command runs
    complete: int
    pruned: int
    failed: int
    running: int  # in the whole study, any worker
    study_trials: int
    best_value: float | None
    best_trial: int | None
    elapsed_s: float
    eta_s: float | None  # None until a trial has finished

    @property
    def done(self) -> int:
        """This command's finished trials, whatever their outcome."""
        return self.complete + self.pruned + self.failed

    def summary(self) -> str:
        """One line for logs: ``4/10 trials (complete 2, pruned 1, failed 1), best ...``."""
        best = (
            "none yet"
            if self.best_value is None
            else f"{self.best_value:.4g} (trial {self.best_trial})"
        )
        eta = "?" if self.eta_s is None else format_duration(self.eta_s)
        return (
            f"{self.done}/{self.target} trials (complete {self.complete}, pruned {self.pruned}, "
            f"failed {self.failed}), best {best}, ETA {eta}"
        )


def snapshot(
    study: optuna.Study,
    *,
    session: str,
    target: int,
    started: float,
    deadline: float | None = None,
) -> StudyProgress:
    """Read the study's trials now and summarise them for the command with id ``session``."""
    trials = study.get_trials(deepcopy=False)
    mine = [t for t in trials if t.user_attrs.get("session") == session]
    counts = {s: sum(1 for t in mine if t.state == s) for s in TrialState}
    best = _best(trials, maximize=study.direction == optuna.study.StudyDirection.MAXIMIZE)
    now = time.time()
    elapsed = now - started
    done = counts[TrialState.COMPLETE] + counts[TrialState.PRUNED] + counts[TrialState.FAIL]
    eta = None
    if done:
        eta = elapsed / done * max(target - done, 0)
        if deadline is not None:
            eta = min(eta, max(deadline - now, 0.0))
    return StudyProgress(
        study=study.study_name,
        target=target,
        complete=counts[TrialState.COMPLETE],
        pruned=counts[TrialState.PRUNED],
        failed=counts[TrialState.FAIL],
        running=sum(1 for t in trials if t.state == TrialState.RUNNING),
        study_trials=len(trials),
        best_value=None if best is None else best.value,
        best_trial=None if best is None else best.number,
        elapsed_s=elapsed,
        eta_s=eta,
    )


def _best(trials: Sequence[FrozenTrial], maximize: bool) -> FrozenTrial | None:
    scored = [
        t
        for t in trials
        if t.state == TrialState.COMPLETE and t.value is not None and math.isfinite(t.value)
    ]
    if not scored:
        return None
    return (max if maximize else min)(scored, key=lambda t: t.value)


def format_duration(seconds: float) -> str:
    """``75`` → ``"1m15s"``; ``4000`` → ``"1h06m"``."""
    s = round(seconds)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"
