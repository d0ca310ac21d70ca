"""One writer per run: an exclusive OS lock on ``runs/<id>/.lock`` while a process trains it.

Every writer of a run's files — `lab train` and `lab train --resume`, the UI's `JobManager`
workers and `lab tune`'s trials — goes through `train_run`, which holds this lock from before it
reads anything until it returns. A second writer fails at once with `RunLocked`, naming the
holder's pid (written into the lock file by the holder). The lock is ``fcntl.flock`` on an open
file: the OS drops it when its holder exits, however it exits (kill -9 included), so a lock file
left behind by a dead process never blocks anyone. Linux/macOS only (``fcntl``), like the lab.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

LOCK_NAME = ".lock"


class RunLocked(ValueError):
    """Another live process holds the run's lock; ``pid`` is that process (None if unknown)."""

    def __init__(self, run_id: str, pid: int | None) -> None:
        who = f"process {pid}" if pid is not None else "another process"
        super().__init__(f"run {run_id} is being trained by {who} (one writer per run)")
        self.pid = pid


@contextlib.contextmanager
def hold_run_lock(run_path: str | Path) -> Iterator[None]:
    """Hold run ``run_path``'s lock for the ``with`` body, or raise `RunLocked` at once."""
    run_path = Path(run_path)
    fd = os.open(run_path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunLocked(run_path.name, _read_pid(run_path / LOCK_NAME)) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # releases the lock; the file stays (harmless: it is the lock, not a flag)


def _read_pid(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None
