"""JobManager: training runs in worker processes that the caller starts, pauses, resumes, stops.

Each job is one run trained by `train_run` in a "spawn" worker (torch limited to one thread).
Workers report over one multiprocessing queue — progress snapshots, then a final message — so
callers read live progress without touching files. Pause blocks the worker inside the learn
callback; stop makes it checkpoint and exit; an exception in the worker becomes status
"failed" with its traceback, a worker that dies without a word (killed, segfault) becomes
"failed" with its exit code, and a NaN loss becomes "diverged". A worker whose parent died
checkpoints and stops by itself (even while paused), so no orphan trains on; so does a worker
sent SIGTERM. Workers ignore SIGINT: Ctrl-C goes to the caller, whose shutdown stops them.
`start_batched_group` trains a group's seeds in one worker (`train_batched`): one job per run,
all sharing that process.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing as mp
import os
import queue
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lab.algos import BATCHED_ALGORITHMS
from lab.server.config import ExperimentConfig
from lab.server.errors import ParameterError
from lab.server.progress import Progress, TrainHooks, TrainingDiverged
from lab.server.run_lock import RunLocked, hold_run_lock
from lab.server.run_status import TERMINAL_STATUSES, RunStatus
from lab.server.runs import Run, create_run, create_runs
from lab.server.trainable import check_group_memory

log = logging.getLogger(__name__)


@dataclass
class Job:
    """One worker process training one run (`id` is the run id)."""

    id: str
    run: Run
    process: Any = field(repr=False)
    pause_event: Any = field(repr=False)
    stop_event: Any = field(repr=False)
    progress: Progress = field(repr=False)
    reported: RunStatus = RunStatus.STARTING
    error: str | None = None
    result: dict[str, Any] | None = None

    @property
    def status(self) -> RunStatus:
        """The worker's status: its last report, or stopping / paused while asked to."""
        if self.reported in TERMINAL_STATUSES:
            return self.reported
        if self.stop_event.is_set():
            return RunStatus.STOPPING
        if self.pause_event.is_set():
            return RunStatus.PAUSED
        return self.reported

    @property
    def alive(self) -> bool:
        return self.process.is_alive()


class _StopFlag:
    """The worker's stop signal: the manager's event, a SIGTERM sent to the worker itself, or
    the worker's parent having died (checked on every call, so a paused orphan notices too)."""

    def __init__(self, event: Any, parent: int) -> None:
        self.event = event
        self.parent = parent
        self.terminated = False

    def request(self, *_: object) -> None:
        """The SIGTERM handler: stop like the manager's stop (checkpoint, status "stopped")."""
        self.terminated = True

    def is_set(self) -> bool:
        return self.terminated or self.event.is_set() or os.getppid() != self.parent


def _worker(run_path: str, resume: bool, q: Any, pause: Any, stop: Any, parent: int) -> None:
    """Entry point of a worker process: train, then post one final message.

    Ctrl-C in a terminal signals the whole process group; the worker ignores SIGINT and
    leaves it to its manager, which stops every worker in turn (a worker interrupted on its
    own would record a KeyboardInterrupt as "failed"). SIGTERM stops it cleanly.
    """
    import signal

    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stop_flag = _StopFlag(stop, parent)
    signal.signal(signal.SIGTERM, stop_flag.request)

    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from lab.server.training import train_run

    run_id = Path(run_path).name

    def on_progress(p: Progress) -> None:
        q.put(("progress", run_id, dataclasses.asdict(p)))

    hooks = TrainHooks(on_progress=on_progress, stop_event=stop_flag, pause_event=pause)
    try:
        res = train_run(run_path, resume=resume, hooks=hooks)
        q.put(("done", run_id, {"status": res.status, "reason": res.reason, "step": res.step,
                                "last_eval": res.last_eval, "best_eval": res.best_eval,
                                "wall_s": res.wall_s}))  # fmt: skip
    except TrainingDiverged as err:
        q.put((RunStatus.DIVERGED, run_id, str(err)))
    except RunLocked as err:  # another process trains it: its status is that process's to write
        q.put((RunStatus.FAILED, run_id, str(err)))
    except BaseException:
        text = traceback.format_exc()
        Run(run_path).write_status(status=RunStatus.FAILED, error=text)
        q.put((RunStatus.FAILED, run_id, text))


def _group_worker(
    run_paths: list[str], resume: bool, q: Any, pauses: list[Any], stops: list[Any], parent: int
) -> None:
    """Entry point of a batched group's worker: the runs' seeds in one learner
    (lab.server.seed_training), one final message per run; signals as `_worker`."""
    import signal

    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    flags = [_StopFlag(stop, parent) for stop in stops]
    signal.signal(signal.SIGTERM, lambda *_: [f.request() for f in flags])

    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from lab.server.seed_training import train_batched

    runs = [Run(p) for p in run_paths]

    def on_progress(p: Progress) -> None:
        q.put(("progress", p.run_id, dataclasses.asdict(p)))

    hooks = [TrainHooks(on_progress=on_progress, stop_event=f, pause_event=pause)
             for f, pause in zip(flags, pauses, strict=True)]  # fmt: skip
    try:
        results = train_batched(runs, resume=resume, hooks=hooks)
    except RunLocked as err:
        for run in runs:
            q.put((RunStatus.FAILED, run.id, str(err)))
        return
    except BaseException:
        text = traceback.format_exc()
        for run in runs:
            if run.status().get("status") not in TERMINAL_STATUSES:
                run.write_status(status=RunStatus.FAILED, error=text)
            q.put((RunStatus.FAILED, run.id, text))
        return
    for run, res in zip(runs, results, strict=True):
        if res is None:  # diverged or failed alone: its status says why
            st = run.status()
            q.put((RunStatus(st["status"]), run.id, str(st.get("error"))))
        else:
            q.put(("done", run.id, {"status": res.status, "reason": res.reason, "step": res.step,
                                    "last_eval": res.last_eval, "best_eval": res.best_eval,
                                    "wall_s": res.wall_s}))  # fmt: skip


def _reap(process: Any) -> None:
    """Collect a worker that has exited, so it does not stay a zombie process until the lab
    stops (reading ``exitcode`` waits for it without blocking; None while it runs)."""
    _ = process.exitcode


class JobManager:
    """Starts and controls training workers; see the module docstring. Use as a context manager."""

    def __init__(self, runs_dir: str | Path = "runs") -> None:
        self.runs_dir = Path(runs_dir)
        self._ctx = mp.get_context("spawn")
        self._queue = self._ctx.Queue()
        self._jobs: dict[str, Job] = {}
        self._lock = threading.RLock()  # the UI polls from one thread and acts from others

    def __enter__(self) -> JobManager:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    # -- starting -------------------------------------------------------------------------------

    def start(self, config: ExperimentConfig, name: str | None = None) -> Job:
        """Create a run for `config` and start training it in a new worker."""
        return self._launch(create_run(config, name=name, runs_dir=self.runs_dir), resume=False)

    def start_group(
        self, config: ExperimentConfig, seeds: int, name: str | None = None
    ) -> list[Job]:
        """N runs of `config` with seeds seed..seed+N-1, all started at once."""
        runs = create_runs(config, seeds=seeds, name=name, runs_dir=self.runs_dir)
        return [self._launch(r, resume=False) for r in runs]

    def start_batched_group(
        self, config: ExperimentConfig, seeds: int, name: str | None = None
    ) -> list[Job]:
        """N runs of `config` (an algorithm of BATCHED_ALGORITHMS: every shipped one) with
        seeds seed..seed+N-1 trained together in one worker as one batched learner
        (lab.server.seed_training); a job per run, sharing that process: stopping a job stops
        its seed, pausing one pauses the group."""
        if config.algo.name not in BATCHED_ALGORITHMS:
            raise ParameterError(
                "algo", f"batched seeds train {', '.join(BATCHED_ALGORITHMS)}, "
                f"not {config.algo.name!r}",
            )  # fmt: skip
        config = config.with_overrides({"train.batched_seeds": True})
        check_group_memory(config, seeds)
        runs = create_runs(config, seeds=seeds, name=name, runs_dir=self.runs_dir)
        for run in runs:
            with hold_run_lock(run.path):
                pass
        pauses = [self._ctx.Event() for _ in runs]
        stops = [self._ctx.Event() for _ in runs]
        proc = self._ctx.Process(
            target=_group_worker,
            args=([str(r.path) for r in runs], False, self._queue, pauses, stops, os.getpid()),
            name=f"lab-train-{runs[0].group}",
            daemon=True,
        )
        jobs = [
            Job(r.id, r, proc, pause, stop,
                Progress(r.id, RunStatus.STARTING, 0, r.config.train.total_steps))
            for r, pause, stop in zip(runs, pauses, stops, strict=True)
        ]  # fmt: skip
        with self._lock:
            for job in jobs:
                self._jobs[job.id] = job
            proc.start()
        return jobs

    def start_run(self, run: Run | str | Path) -> Job:
        """Start training an existing, not yet trained run folder (e.g. from `create_runs`)."""
        return self._launch(run if isinstance(run, Run) else Run(run), resume=False)

    def resume_run(self, run: Run | str | Path) -> Job:
        """Continue a stopped or interrupted run from its latest checkpoint in a new worker."""
        run = run if isinstance(run, Run) else Run(run)
        old = self._jobs.get(run.id)
        if old is not None and old.alive:
            raise ValueError(f"run {run.id} is already being trained by a live worker")
        return self._launch(run, resume=True)

    def _launch(self, run: Run, resume: bool) -> Job:
        with hold_run_lock(run.path):  # refuse at once a run another process trains (RunLocked)
            pass
        pause, stop = self._ctx.Event(), self._ctx.Event()
        proc = self._ctx.Process(
            target=_worker,
            args=(str(run.path), resume, self._queue, pause, stop, os.getpid()),
            name=f"lab-train-{run.id}",
            daemon=True,
        )
        total = run.config.train.total_steps
        job = Job(run.id, run, proc, pause, stop, Progress(run.id, RunStatus.STARTING, 0, total))
        with self._lock:
            self._jobs[run.id] = job
            proc.start()
        return job

    # -- control ---------------------------------------------------------------------------------

    def pause(self, job_id: str) -> None:
        """Make the worker block at its next step (until `resume`)."""
        self.get(job_id).pause_event.set()

    def resume(self, job_id: str) -> None:
        """Un-pause a paused worker (to continue a finished/stopped run, use `resume_run`)."""
        self.get(job_id).pause_event.clear()

    def stop(self, job_id: str, wait: bool = False, timeout: float | None = None) -> Job:
        """Ask the worker to checkpoint and exit; with wait=True block until it has."""
        job = self.get(job_id)
        job.stop_event.set()
        return self.wait(job_id, timeout) if wait else job

    # -- observing -------------------------------------------------------------------------------

    def get(self, job_id: str) -> Job:
        self.poll()
        if job_id not in self._jobs:
            raise KeyError(f"no job {job_id!r}")
        return self._jobs[job_id]

    def jobs(self) -> list[Job]:
        self.poll()
        with self._lock:
            return list(self._jobs.values())

    def progress(self, job_id: str) -> Progress:
        """The latest progress of a job, with its current status."""
        job = self.get(job_id)
        return dataclasses.replace(job.progress, status=job.status)

    def wait(self, job_id: str, timeout: float | None = None) -> Job:
        """Block until the job has a final status and its worker exited (or `timeout` passed)."""
        job = self.get(job_id)
        deadline = None if timeout is None else time.monotonic() + timeout
        while job.status not in TERMINAL_STATUSES or job.process.is_alive():
            if deadline is not None and time.monotonic() >= deadline:
                break
            job.process.join(0.05)
            self.poll()
        return job

    def poll(self) -> None:
        """Apply every message the workers have sent; detect workers that died silently."""
        with self._lock:
            self._poll()

    def _poll(self) -> None:
        dead = [
            j
            for j in self._jobs.values()
            if j.reported not in TERMINAL_STATUSES and not j.process.is_alive()
        ]
        while True:
            try:
                kind, job_id, payload = self._queue.get_nowait()
            except queue.Empty:
                break
            job = self._jobs.get(job_id)
            if job is not None:
                self._apply(job, kind, payload)
        for job in self._jobs.values():
            _reap(job.process)
        for job in dead:
            if job.reported not in TERMINAL_STATUSES:
                job.reported = RunStatus.FAILED
                job.error = (
                    f"worker process exited with code {job.process.exitcode} without a result"
                )

    @staticmethod
    def _apply(job: Job, kind: str, payload: Any) -> None:
        if kind == "progress":
            job.progress = Progress(**payload)
            if job.reported not in TERMINAL_STATUSES:
                status = RunStatus(payload["status"])
                job.reported = RunStatus.RUNNING if status == RunStatus.PAUSED else status
        elif kind == "done":
            job.result = payload
            job.reported = RunStatus(payload["status"])
        elif kind in (RunStatus.FAILED, RunStatus.DIVERGED):
            job.reported, job.error = RunStatus(kind), payload
            log.warning("job %s %s: %s", job.id, kind, payload.strip().splitlines()[-1])

    def shutdown(self, timeout: float = 30.0) -> None:
        """Stop every live worker (they checkpoint), terminating any that overrun `timeout`."""
        with self._lock:
            live = [j for j in self._jobs.values() if j.process.is_alive()]
        for job in live:
            job.stop_event.set()
        deadline = time.monotonic() + timeout
        for job in live:
            job.process.join(max(deadline - time.monotonic(), 0.1))
            if job.process.is_alive():
                log.warning("worker %s did not stop in time; terminating it", job.id)
                job.process.terminate()
                job.process.join(5)
        self.poll()
