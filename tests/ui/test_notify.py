"""What a guarded handler's error reads as in the browser's notification."""

from __future__ import annotations

import pytest

from lab.ui.notify import user_message


@pytest.mark.parametrize(
    ("err", "text"),
    [
        (ValueError('Device: ... use "cpu"'), 'Device: ... use "cpu"'),  # its own quotes stay
        (KeyError("run 'x': no such run"), "run 'x': no such run"),  # not KeyError's repr
        (FileNotFoundError("checkpoint not found: a.pt"), "checkpoint not found: a.pt"),
    ],
)
def test_an_error_reads_as_written(err: Exception, text: str) -> None:
    assert user_message(err) == text
