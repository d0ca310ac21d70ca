"""What a running training reports: the `Progress` snapshot, the hooks it calls, its result."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from lab.server.run_status import RunStatus

if TYPE_CHECKING:
    from lab.server.runs import Run


class Flag(Protocol):
    """threading.Event, multiprocessing.Event, or anything with is_set()."""

    def is_set(self) -> bool: ...


@dataclass
class Progress:
    """A live snapshot of one run, cheap to make and to send between processes."""

    run_id: str
    status: RunStatus
    step: int
    total_steps: int
    steps_per_s: float = 0.0
    eta_s: float | None = None
    elapsed_s: float = 0.0
    episodes: int = 0
    mean_return: float | None = None
    success_rate: float | None = None
    last_eval: dict[str, Any] | None = None


@dataclass
class TrainHooks:
    """Optional callbacks and control flags for `train_run`.

    on_progress gets a Progress every `progress_interval_s` of wall time (and on status
    changes); on_eval gets (step, eval row + the run's training seconds "elapsed_s") after each
    evaluation and stops the run by returning False; stop_event set → checkpoint and return;
    pause_event set → block until cleared (or stopped).
    """

    on_progress: Callable[[Progress], None] | None = None
    on_eval: Callable[[int, dict[str, Any]], bool | None] | None = None
    stop_event: Flag | None = None
    pause_event: Flag | None = None
    progress_interval_s: float = 0.5


@dataclass
class TrainResult:
    """How a `train_run` call ended."""

    run: Run
    status: RunStatus  # FINISHED | STOPPED
    reason: str  # "done" | "on_eval" | "stop_event"
    step: int
    last_eval: dict[str, Any] | None = None
    best_eval: dict[str, Any] | None = None
    wall_s: float = 0.0


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the run is marked "diverged" (tuning prunes such trials)."""

    def __init__(self, step: int, metric: str, value: float) -> None:
        super().__init__(f"training diverged at step {step}: {metric} = {value}")
        self.step, self.metric, self.value = step, metric, value
