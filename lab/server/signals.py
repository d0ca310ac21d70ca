"""SIGTERM as a user stop: ``kill`` (or a scheduler's stop) unwinds like Ctrl-C.

Inside :func:`sigterm_interrupts` a SIGTERM raises :class:`Terminated`, a
``KeyboardInterrupt``, wherever the main thread is, so the code that already handles Ctrl-C
(a run marked "interrupted" with its metric files flushed, an Optuna trial marked failed) runs
for it too. Used by `lab train`, `lab tune` and `lab tune`'s worker processes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from types import FrameType
from typing import Any


class Terminated(KeyboardInterrupt):
    """A SIGTERM, raised as a KeyboardInterrupt so that it unwinds like Ctrl-C."""


class SigtermGate:
    """Where, inside `sigterm_interrupts`, a SIGTERM may raise `Terminated`.

    Open (the default) it raises at once. Inside ``closed()`` it is held back and raised when
    the gate opens again: at the end of the outermost ``closed()`` block or on entry to an
    ``open()`` block. A tune worker runs Optuna's bookkeeping closed (an exception raised
    while Optuna writes a trial's state, or inside a storage transaction, left the trial
    RUNNING, its SQLite lock held, and the worker alive) and only training open."""

    def __init__(self) -> None:
        self._closed = 0
        self._pending: int | None = None
        self._raised: list[float] = []

    @contextlib.contextmanager
    def closed(self) -> Iterator[None]:
        """Hold SIGTERMs back while the block runs; raise a held one after it."""
        self._closed += 1
        try:
            yield
        finally:
            self._closed -= 1
        self._raise_pending()

    @contextlib.contextmanager
    def open(self) -> Iterator[None]:
        """Let SIGTERMs raise while the block runs, even inside ``closed()``; a held one
        raises on entry."""
        outer, self._closed = self._closed, 0
        try:
            self._raise_pending()
            yield
        finally:
            self._closed = outer

    def _raise_pending(self) -> None:
        if self._closed == 0 and self._pending is not None:
            signum, self._pending = self._pending, None
            self._raise(signum)

    def _raise(self, signum: int) -> None:
        self._raised.append(time.monotonic())
        raise Terminated(signum)

    def swallowed(self, signum: int) -> None:
        """A `Terminated` this gate raised was dropped where Python only prints exceptions (a
        ctypes callback — numba compiling —, a weakref callback, a finaliser): nothing unwound,
        so forget that raise and signal this process again, to raise where it can land."""
        if self._raised:
            self._raised.pop()
        # from another thread a moment later: sent from here, the handler would run (and be
        # dropped again) inside the hook that reports the drop
        resend = threading.Timer(RESEND_S, os.kill, (os.getpid(), signum))
        resend.daemon = True
        resend.start()

    def handle(self, signum: int, _frame: FrameType | None) -> None:
        """The SIGTERM handler: raise, hold back, or ignore a repeat (see `sigterm_interrupts`)."""
        if self._raised and time.monotonic() - self._raised[-1] < REPEAT_IGNORED_S:
            return
        if self._closed:
            self._pending = signum
            return
        self._raise(signum)


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[SigtermGate]:
    """While the block runs, a SIGTERM raises `Terminated` in the main thread, where the
    yielded `SigtermGate` allows it; repeats within `REPEAT_IGNORED_S` of a raise are
    ignored, so that a second signal cannot cut the clean-up the first one started. A later
    one raises again. Python may run the handler inside a ctypes callback (numba compiling),
    a weakref callback or a finaliser, whose exceptions it only prints ("Exception ignored
    on ..."): such a swallowed `Terminated` is seen by `sys.unraisablehook` and the signal
    sent again (`SigtermGate.swallowed`) — a tune trial once trained to its end after its
    one SIGTERM was dropped in llvmlite's callback. The previous handler and hook are back
    afterwards. Off the main thread nothing changes (Python delivers signals only there)."""
    gate = SigtermGate()
    if threading.current_thread() is not threading.main_thread():
        yield gate
        return
    previous_hook = sys.unraisablehook

    def resend_swallowed(unraisable: Any) -> None:
        previous_hook(unraisable)
        if isinstance(unraisable.exc_value, Terminated):
            gate.swallowed(int(unraisable.exc_value.args[0]))

    previous = signal.signal(signal.SIGTERM, gate.handle)
    sys.unraisablehook = resend_swallowed
    try:
        yield gate
    finally:
        sys.unraisablehook = previous_hook
        signal.signal(signal.SIGTERM, previous)


#: prctl option asking Linux to signal this process when its parent thread exits.
_PR_SET_PDEATHSIG = 1
#: How often the watchdog checks that the parent is still there, and re-signals an orphan (s).
WATCHDOG_S = 1.0
#: How long after a SIGTERM further ones are ignored (the first one's clean-up runs meanwhile).
REPEAT_IGNORED_S = 5.0
#: How long after a dropped `Terminated` the SIGTERM is sent again (s).
RESEND_S = 0.05


def exit_with_parent(parent_pid: int) -> None:
    """Send this process a SIGTERM when process ``parent_pid`` (its parent) dies, however it
    dies (kill -9 included), so a worker never outlives the command that started it: under
    `sigterm_interrupts` it then stops as on ``kill`` (a tuning trial failed, its run
    "interrupted", the trial re-queued by the study's usual path).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGTERM)``, checked once against a parent that died before
    the call. Everywhere: a daemon thread that polls ``os.getppid()`` every `WATCHDOG_S` seconds
    (an orphan is re-parented, so its parent pid changes) and from then on signals this process
    again every `REPEAT_IGNORED_S`, in case the first SIGTERM's `Terminated` was swallowed (see
    `sigterm_interrupts`)."""
    import ctypes
    import ctypes.util

    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) == 0
            if armed and os.getppid() != parent_pid:  # the parent died before prctl took hold
                os.kill(os.getpid(), signal.SIGTERM)
        except OSError:
            pass

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(WATCHDOG_S)
        while True:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(REPEAT_IGNORED_S + WATCHDOG_S)

    threading.Thread(target=watch, name="lab-parent-watchdog", daemon=True).start()
