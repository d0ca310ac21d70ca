"""`LatestOnly`: recompute something in one background thread, debounced, newest request wins.

What the stress map needs while a user drags an obstacle: dozens of edits a second, each making
the previous map stale. `LatestOnly.submit` hands over a request and returns at once; the
worker waits until no newer request has arrived for ``debounce_s``, then computes the newest
one. A request submitted while a computation runs cancels it (the computing function is given
a ``cancel()`` to poll) and is computed next, so the result that arrives is always the one for
the latest request and never more than one computation is running.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

log = logging.getLogger(__name__)

Req = TypeVar("Req")
Res = TypeVar("Res")


class LatestOnly(Generic[Req, Res]):
    """Runs ``compute(request, cancel) -> result | None`` for the newest submitted request.

    ``on_result(request, result)`` is called from the worker thread with each finished result
    (None results, i.e. cancelled runs, are dropped); ``on_error(request, exc)`` when compute
    raises (default: log it). Call `close` to stop the thread."""

    def __init__(
        self,
        compute: Callable[[Req, Callable[[], bool]], Res | None],
        on_result: Callable[[Req, Res], None],
        *,
        debounce_s: float = 0.2,
        on_error: Callable[[Req, Exception], None] | None = None,
        name: str = "lab-background",
    ) -> None:
        self._compute = compute
        self._on_result = on_result
        self._on_error = on_error
        self.debounce_s = debounce_s
        self._cond = threading.Condition()
        self._pending: Req | None = None
        self._has_pending = False
        self._submitted_at = 0.0
        self._generation = 0
        self._closed = False
        self.busy = False  # a computation is running
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, request: Req) -> None:
        """Ask for ``request``'s result; supersedes every earlier request."""
        with self._cond:
            self._pending, self._has_pending = request, True
            self._submitted_at = time.monotonic()
            self._generation += 1
            self._cond.notify_all()

    def cancel(self) -> None:
        """Drop the pending request and stop the running computation (no result arrives)."""
        with self._cond:
            self._pending, self._has_pending = None, False
            self._generation += 1
            self._cond.notify_all()

    @property
    def idle(self) -> bool:
        """Nothing pending and nothing running."""
        with self._cond:
            return not self._has_pending and not self.busy

    def close(self) -> None:
        """Stop the worker (a running computation is cancelled) and wait for it."""
        with self._cond:
            self._closed = True
            self._generation += 1
            self._cond.notify_all()
        self._thread.join(timeout=5.0)

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._closed:
                    if self._has_pending:
                        wait = self._submitted_at + self.debounce_s - time.monotonic()
                        if wait <= 0:
                            break
                        self._cond.wait(wait)
                    else:
                        self._cond.wait()
                if self._closed:
                    return
                request, generation = self._pending, self._generation
                self._pending, self._has_pending = None, False
                self.busy = True
            try:
                result = self._compute(request, lambda g=generation: self._generation != g)
                if result is not None and self._generation == generation:
                    self._on_result(request, result)
            except Exception as err:
                if self._on_error is not None:
                    self._on_error(request, err)
                else:
                    log.exception("background computation failed")
            finally:
                with self._cond:
                    self.busy = False
                    self._cond.notify_all()
