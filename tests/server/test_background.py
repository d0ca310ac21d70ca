"""LatestOnly: debounced, one computation at a time, the newest request wins."""

from __future__ import annotations

import threading
import time

from lab.server import LatestOnly
from tests.ui.helpers import wait_for


def test_newest_request_wins_and_cancels_the_running_one() -> None:
    started: list[int] = []
    results: list[tuple[int, int]] = []
    release = threading.Event()

    def compute(request: int, cancel) -> int | None:
        started.append(request)
        while not release.is_set():
            if cancel():
                return None
            time.sleep(0.005)
        return request * 10

    worker = LatestOnly(compute, lambda q, r: results.append((q, r)), debounce_s=0.05)
    try:
        worker.submit(1)
        wait_for(lambda: started == [1], 5, "the first computation")
        for k in range(2, 6):  # a burst: only its last one is computed
            worker.submit(k)
        release.set()
        wait_for(lambda: worker.idle and results, 5, "the newest result")
        assert results == [(5, 50)]
        assert started == [1, 5]
    finally:
        worker.close()


def test_errors_are_reported_and_the_worker_goes_on() -> None:
    errors: list[str] = []
    results: list[int] = []

    def compute(request: int, cancel) -> int:
        if request < 0:
            raise ValueError("negative")
        return request

    worker = LatestOnly(
        compute,
        lambda q, r: results.append(r),
        debounce_s=0.0,
        on_error=lambda q, e: errors.append(str(e)),
    )
    try:
        worker.submit(-1)
        wait_for(lambda: errors, 5, "the error")
        worker.submit(3)
        wait_for(lambda: results, 5, "the result after the error")
        assert errors == ["negative"] and results == [3]
    finally:
        worker.close()
