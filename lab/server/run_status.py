"""`RunStatus`: every state a training run can be in, and the groups the engine and UI act on.

A run's ``status.json`` holds the value as a plain string (``RunStatus`` is a ``StrEnum``, so a
status read back from the file compares equal to its member, and one written is its value).
Lifecycle: created → starting → running ⇄ paused → stopping → finished | stopped, or on the way
failed (an exception), diverged (a NaN loss) or interrupted (Ctrl-C, SIGTERM, or a live status
whose process is gone, as `Run.status` reports it).
"""

from __future__ import annotations

from enum import StrEnum


class RunStatus(StrEnum):
    """The status of a run (``status.json``) or of its worker (``Job.status``)."""

    CREATED = "created"  # folder made, nothing trained yet
    STARTING = "starting"  # a worker process is being started
    RUNNING = "running"
    PAUSED = "paused"
    STOPPING = "stopping"  # asked to stop; checkpointing
    FINISHED = "finished"  # the budget is spent, or stop_at_success was reached
    STOPPED = "stopped"  # stopped on request before the budget was spent
    INTERRUPTED = "interrupted"  # Ctrl-C / SIGTERM, or its process died while live
    FAILED = "failed"  # an exception; status.json has the error
    DIVERGED = "diverged"  # a loss became NaN or infinite


#: A worker may still be writing the run.
LIVE_STATUSES = frozenset(
    {RunStatus.STARTING, RunStatus.RUNNING, RunStatus.PAUSED, RunStatus.STOPPING}
)
#: A worker's last word: it writes no more.
TERMINAL_STATUSES = frozenset(
    {RunStatus.FINISHED, RunStatus.STOPPED, RunStatus.FAILED, RunStatus.DIVERGED}
)
#: Runs that resuming continues from their latest checkpoint in a new worker.
RESUMABLE_STATUSES = (RunStatus.STOPPED, RunStatus.INTERRUPTED, RunStatus.FAILED)
