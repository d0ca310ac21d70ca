"""SIGTERM as a user stop: ``kill`` (or a scheduler's stop) unwinds like Ctrl-C.

Inside :func:`sigterm_interrupts` a SIGTERM raises :class:`Terminated`, a
``KeyboardInterrupt``, wherever the main thread is, so the code that already handles Ctrl-C
(a run marked "interrupted" with its metric files flushed, an Optuna trial marked failed) runs
for it too. Used by `lab train`, `lab tune` and `lab tune`'s worker processes.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType


class Terminated(KeyboardInterrupt):
    """A SIGTERM, raised as a KeyboardInterrupt so that it unwinds like Ctrl-C."""


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """While the block runs, the first SIGTERM raises `Terminated` in the main thread; later
    ones are ignored, so that a second signal cannot cut the clean-up the first one started.
    The previous handler is back afterwards. Off the main thread nothing changes (Python
    delivers signals only there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_terminated(signum: int, _frame: FrameType | None) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
