"""SIGTERM in the middle of `lab train` is a user stop, like Ctrl-C: status.json says
"interrupted", the metric files end on whole rows, the exit code is non-zero, and
`lab train --resume` finishes the run with no duplicated and no missing metric rows.

SIGTERM flushes the rows buffered since the last checkpoint, so the resume has rows to drop;
the experiment (tests/server/test_resume.py) makes every evaluation after the first one land
past the only checkpoint before the end.
"""

from __future__ import annotations

import json
import signal
import time

import pytest

from lab.cli import main
from lab.server import Run
from tests.server.test_resume import (
    FIRST_CKPT,
    _lab,
    assert_resumed_like_reference,
    far_goal_config,
    rows_past_checkpoint,
    stopped_and_resumed,
    wait_for,
)


@pytest.mark.slow
def test_sigterm_marks_the_run_interrupted_and_resume_completes_it(
    tmp_path, tiny_config, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    cfg = far_goal_config(tiny_config, total_steps=1600)
    (tmp_path / "exp.toml").write_text(cfg.to_toml())
    proc = _lab("train", "exp.toml", "--name", "t", "--runs-dir", "runs", cwd=tmp_path)
    path = tmp_path / "runs" / "t-s0"
    # Two evaluations past the checkpoint at 200: at least 100 vector steps, so every env has
    # finished an episode (60 steps at most) and train rows (every 100 steps) are due too.
    wait_for(proc, lambda: rows_past_checkpoint(path).get("evals", 0) >= 2, "two evaluations")
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 128 + signal.SIGTERM, out[-2000:]
    # The file itself, not Run.status() (which calls any dead "running" run interrupted).
    status = json.loads((path / "status.json").read_text())
    assert status["status"] == "interrupted", status
    for table in ("episodes", "evals", "train"):
        text = (path / f"{table}.csv").read_text()
        assert text.endswith("\n"), f"{table}.csv ends in a partial row"
    past = rows_past_checkpoint(path)
    assert all(past.values()) and set(past) == {"episodes", "evals", "train"}, past
    run = Run(path)
    assert run.checkpoints()[-1][0] == FIRST_CKPT

    assert main(["train", "--resume", "t-s0", "--runs-dir", "runs"]) == 0
    assert "t-s0: finished at step 1600" in capsys.readouterr().out
    assert_resumed_like_reference(run, stopped_and_resumed(cfg, tmp_path / "ref", "t"), cfg)


def test_a_sigterm_swallowed_somewhere_does_not_disarm_later_ones(monkeypatch) -> None:
    """Python prints and drops an exception raised in a weakref callback or a finaliser: a
    SIGTERM handled there must not leave the process deaf to the next one (a tune worker once
    trained on as an orphan after its one parent-death signal was dropped in SQLAlchemy's
    weakref callback). Here an except clause drops it, deterministically."""
    import os

    from lab.server import signals

    monkeypatch.setattr(signals, "REPEAT_IGNORED_S", 0.2)
    reached = []
    with pytest.raises(signals.Terminated), signals.sigterm_interrupts():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler runs here, interrupting the sleep
        except signals.Terminated:
            reached.append("dropped")
        os.kill(os.getpid(), signal.SIGTERM)  # a repeat at once: ignored (clean-up time)
        time.sleep(0.05)
        reached.append("still running")
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGTERM)  # a later one stops the block
        time.sleep(1.0)
        reached.append("not reached")
    assert reached == ["dropped", "still running"]


def _sigterm_self() -> None:
    """Send this process a SIGTERM and give the handler the next bytecode to run at."""
    import os

    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(0.05)


def test_a_closed_gate_holds_a_sigterm_back_until_the_outermost_block_ends() -> None:
    """A tune worker stores a trial's state with the gate closed: a SIGTERM there must not cut
    the storage write (it once left the trial RUNNING and the worker alive); it raises after."""
    from lab.server import signals

    reached = []
    with pytest.raises(signals.Terminated), signals.sigterm_interrupts() as gate:
        with gate.closed():
            with gate.closed():
                _sigterm_self()
                reached.append("inner")
            reached.append("outer")  # still closed: held back
        reached.append("not reached")
    assert reached == ["inner", "outer"]


def test_an_open_block_inside_a_closed_one_raises_a_held_sigterm_on_entry() -> None:
    """Training runs open inside the worker's closed loop: a SIGTERM held back while Optuna
    asked for the trial raises as training starts, so the trial is failed, not run."""
    from lab.server import signals

    reached = []
    with signals.sigterm_interrupts() as gate, gate.closed():
        _sigterm_self()
        with pytest.raises(signals.Terminated), gate.open():
            reached.append("not reached")
        reached.append("closed again")
        _sigterm_self()  # within REPEAT_IGNORED_S of the raise: ignored
    assert reached == ["closed again"]


def test_an_open_gate_raises_at_once() -> None:
    from lab.server import signals

    with (
        pytest.raises(signals.Terminated),
        signals.sigterm_interrupts() as gate,
        gate.closed(),
        gate.open(),
    ):
        _sigterm_self()
        pytest.fail("the SIGTERM did not raise in the open block")


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the drop
def test_a_sigterm_python_drops_in_a_callback_is_sent_again_and_stops_the_block() -> None:
    """The handler can run inside a callback whose exceptions Python only prints (llvmlite's
    ctypes callback while numba compiles, here a weakref callback): that Terminated unwinds
    nothing, so the signal is sent again and raises in the block's own code."""
    import weakref

    from lab.server import signals

    class Thing:
        pass

    thing = Thing()
    reached = []

    def callback(_ref: weakref.ref) -> None:
        _sigterm_self()  # raises in here: printed as "Exception ignored", then dropped
        reached.append("not reached")

    ref = weakref.ref(thing, callback)
    with pytest.raises(signals.Terminated), signals.sigterm_interrupts():
        del thing  # the callback runs and swallows the first Terminated
        reached.append("after the callback")
        time.sleep(1.0)  # the signal sent again raises here
        reached.append("not reached either")
    assert reached == ["after the callback"] and ref() is None
