"""`tune`: run a command's share of a study — in this process, or in `--jobs` worker processes.

The study is opened (created or resumed) here first, then ``jobs`` workers each load it from
the same storage and run trials until the command's ``trials`` are used up (a shared counter
hands out trial slots, so the command runs exactly that many) or ``timeout`` has passed (no
trial starts after it; running ones finish). Workers are separate processes because training
holds the GIL; with ``jobs == 1`` the trials run in this process. Other `lab tune` commands
on other machines may work on the same study at the same time through a shared storage.

Each worker's sampler is seeded from the base seed, its index and the study's size when it
starts, so one command with one worker is reproducible and resumed or parallel workers do
not replay each other's random start-up trials. Workers on other machines should be given
their own ``--seed``.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.sharedctypes import Synchronized
from pathlib import Path

import optuna
from optuna.storages import RDBStorage

from lab.server.errors import ParameterError
from lab.server.signals import SigtermGate, Terminated, exit_with_parent, sigterm_interrupts
from lab.server.tune.experiment import TuneExperiment, load_experiment
from lab.server.tune.objective import (
    TrialObjective,
    check_objective,
    default_objective,
    direction_of,
)
from lab.server.tune.progress import StudyProgress, snapshot
from lab.server.tune.study import (
    ATTR_BASE_CONFIG,
    ATTR_EXPERIMENT,
    ATTR_OBJECTIVE,
    ATTR_SPACE,
    DEFAULT_STORAGE,
    make_pruner,
    make_sampler,
    make_storage,
    open_study,
)

log = logging.getLogger(__name__)
POLL_S = 1.0
#: How long the command waits for each stopped worker to exit before it terminates it (s).
WORKER_JOIN_S = 30.0
#: How long a terminated worker has to exit before it is killed (s): its SIGTERM gate holds the
#: signal back outside training, and a worker stuck there must not hold the command open.
WORKER_KILL_S = 10.0


@dataclass(frozen=True)
class TuneSettings:
    """Everything one `lab tune` command needs (picklable: it is sent to worker processes)."""

    experiment: str
    trials: int = 20
    study: str | None = None  # default: the experiment's name or file stem
    storage: str = DEFAULT_STORAGE
    sampler: str = "tpe"
    pruner: str = "median"
    jobs: int = 1
    timeout: float | None = None
    seed: int | None = None  # default: the experiment's train.seed
    objective: str | None = None  # default: the study's, else success_rate (mean_return: gym)
    startup_trials: int = 5  # random trials before TPE/CMA-ES model, and before pruning
    runs_dir: str = "runs"


ProgressCallback = Callable[[StudyProgress], None]


def tune(
    settings: TuneSettings,
    on_progress: ProgressCallback | None = None,
    sigterm: SigtermGate | None = None,
) -> StudyProgress:
    """Run ``settings.trials`` trials of the study; returns the final progress snapshot.
    ``sigterm``: the gate of the caller's `sigterm_interrupts`, so that with ``jobs == 1`` a
    SIGTERM raises only inside a trial's training (see `run_worker`)."""
    _check(settings)
    exp = load_experiment(settings.experiment)
    settings = _resolve(settings, exp)
    storage = make_storage(settings.storage)
    study = open_study(
        settings.study,
        storage,
        direction=direction_of(settings.objective),
        attrs={
            ATTR_OBJECTIVE: settings.objective,
            ATTR_SPACE: exp.space.to_table(),
            ATTR_BASE_CONFIG: exp.config.resolved().to_dict(),
            ATTR_EXPERIMENT: str(Path(settings.experiment).resolve()),
        },
    )
    started = time.time()
    command = _Command(
        session=uuid.uuid4().hex[:12],
        slots=mp.get_context("spawn").Value("i", settings.trials),
        deadline=None if settings.timeout is None else started + settings.timeout,
        first_seed=settings.seed + len(study.trials),
    )

    def report() -> StudyProgress:
        progress = snapshot(
            study,
            session=command.session,
            target=settings.trials,
            started=started,
            deadline=command.deadline,
        )
        if on_progress is not None:
            on_progress(progress)
        return progress

    log.info(
        "study %r in %s: %d trials, %d job(s)",
        settings.study,
        settings.storage,
        settings.trials,
        settings.jobs,
    )
    if settings.jobs == 1:

        def after_trial(_study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
            log.info("trial %d %s: %s", trial.number, trial.state.name.lower(), report().summary())

        report()
        run_worker(settings, command, 0, exp=exp, callbacks=[after_trial], sigterm=sigterm)
    else:
        _run_workers(settings, command, report, storage)
    return report()


@dataclass(frozen=True)
class _Command:
    """What the workers of one command share: its session id (stored on each trial), the
    trial slots left, the deadline for starting trials, and the base of the sampler seeds."""

    session: str
    slots: Synchronized
    deadline: float | None
    first_seed: int

    def claim(self) -> bool:
        """Take a trial slot if one is left and the deadline has not passed."""
        if self.deadline is not None and time.time() >= self.deadline:
            return False
        with self.slots.get_lock():
            if self.slots.value <= 0:
                return False
            self.slots.value -= 1
            return True


def _check(settings: TuneSettings) -> None:
    if settings.trials < 1:
        raise ParameterError("trials", f"must be >= 1, got {settings.trials}")
    if settings.jobs < 1:
        raise ParameterError("jobs", f"must be >= 1, got {settings.jobs}")
    if settings.timeout is not None and settings.timeout <= 0:
        raise ParameterError("timeout", f"must be > 0 seconds, got {settings.timeout}")
    if settings.startup_trials < 0:
        raise ParameterError("startup_trials", f"must be >= 0, got {settings.startup_trials}")
    make_sampler(settings.sampler, None, settings.startup_trials)  # a bad name fails here
    make_pruner(settings.pruner, settings.startup_trials)


def _resolve(settings: TuneSettings, exp: TuneExperiment) -> TuneSettings:
    """Fill in defaults that depend on the experiment file and on an existing study."""
    study = settings.study or exp.default_study_name
    seed = exp.config.train.seed if settings.seed is None else settings.seed
    objective = settings.objective
    if objective is None:
        objective = _stored_objective(settings.storage, study) or default_objective(exp.config)
    check_objective(objective, exp.config)
    return replace(settings, study=study, seed=seed, objective=objective)


def _stored_objective(storage: str, study: str) -> str | None:
    """The objective an existing study was created with (None if there is no such study)."""
    store = make_storage(storage)
    if study not in optuna.get_all_study_names(store):
        return None
    return optuna.load_study(study_name=study, storage=store).user_attrs.get(ATTR_OBJECTIVE)


def run_worker(
    settings: TuneSettings,
    command: _Command,
    index: int,
    exp: TuneExperiment | None = None,
    callbacks: list[Callable[[optuna.Study, optuna.trial.FrozenTrial], None]] | None = None,
    sigterm: SigtermGate | None = None,
) -> None:
    """Load the study and run trials while the command has slots and time left.

    With ``sigterm`` (the gate of an enclosing `sigterm_interrupts`), a SIGTERM raises only
    while a trial trains: one raised inside Optuna's own bookkeeping or a storage write left
    the trial RUNNING and the process alive. One held back outside raises once the current
    trial's state is stored, and the worker stops."""
    exp = exp or load_experiment(settings.experiment)
    study = optuna.load_study(
        study_name=settings.study,
        storage=make_storage(settings.storage),
        sampler=make_sampler(
            settings.sampler, command.first_seed + 7919 * index, settings.startup_trials
        ),
        pruner=make_pruner(settings.pruner, settings.startup_trials),
    )
    objective = TrialObjective(
        config=exp.config,
        space=exp.space,
        metric=settings.objective,
        study_name=settings.study,
        base_seed=settings.seed,
        runs_dir=Path(settings.runs_dir),
        session=command.session,
        sigterm=sigterm or SigtermGate(),
    )
    with objective.sigterm.closed():
        while command.claim():
            study.optimize(objective, n_trials=1, catch=(Exception,), callbacks=callbacks)


def _run_workers(
    settings: TuneSettings,
    command: _Command,
    report: Callable[[], StudyProgress],
    storage: RDBStorage,
) -> None:
    """Start ``settings.jobs`` worker processes and report progress (from ``storage``) until
    they have exited."""
    ctx = mp.get_context("spawn")
    level = logging.getLogger().level
    workers = [
        ctx.Process(
            target=_worker_main,
            args=(settings, command, i, level, os.getpid()),
            name=f"lab-tune-{i}",
        )
        for i in range(settings.jobs)
    ]
    for w in workers:
        w.start()
    try:
        done = -1
        while any(w.is_alive() for w in workers):
            time.sleep(POLL_S)
            progress = report()
            if progress.done != done:
                done = progress.done
                log.info("%s", progress.summary())
    except KeyboardInterrupt as stop:
        # The stop may have cut a progress read short, leaving its transaction open: on
        # SQLite its lock would keep every worker from failing its trial while this process
        # waits for them. Roll it back first.
        storage.remove_session()
        if isinstance(stop, Terminated):
            # A SIGTERM reached this process only (Ctrl-C reaches the whole process group):
            # pass it on, so that each worker fails its trial and stops cleanly.
            for w in workers:
                if w.is_alive():
                    w.terminate()
        raise
    finally:
        stop_workers(workers)
    crashed = [w.name for w in workers if w.exitcode != 0]
    if crashed:
        log.warning("worker(s) %s exited abnormally", ", ".join(crashed))


def stop_workers(
    workers: list[mp.process.BaseProcess],
    join_s: float = WORKER_JOIN_S,
    kill_s: float = WORKER_KILL_S,
) -> None:
    """Wait up to ``join_s`` for each worker to exit, then terminate it (its trial fails as on
    SIGTERM), and kill it if it is still alive ``kill_s`` later. A killed worker's trial stays
    RUNNING until its heartbeat is stale; the next worker of the study to start a trial fails it
    (lab.server.tune.study). Bounded: this returns at most ``len(workers) · (join_s + kill_s)``
    after it is called."""
    for w in workers:
        w.join(timeout=join_s)
        if w.is_alive():
            w.terminate()
            w.join(timeout=kill_s)
        if w.is_alive():
            log.warning("worker %s ignored SIGTERM for %.0f s: killing it", w.name, kill_s)
            w.kill()
            w.join()


def _worker_main(
    settings: TuneSettings, command: _Command, index: int, log_level: int, parent: int
) -> None:
    """Entry point of a worker process: logging like the parent's, Optuna's per-trial
    messages left to the parent's progress reports. The worker stops (its trial failed, as on
    SIGTERM) when its parent dies, even by kill -9: it never trains on as an orphan."""
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        with sigterm_interrupts() as gate:
            exit_with_parent(parent)
            run_worker(settings, command, index, sigterm=gate)
    except KeyboardInterrupt as stop:  # the trial is failed and its run interrupted by now
        # Everything is stored: leave without the interpreter's teardown of torch, numba and
        # SQLAlchemy state, which under load once kept a stopped worker alive past the parent's
        # 30 s wait (its trial already failed, its run already "interrupted").
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(128 + signal.SIGTERM if isinstance(stop, Terminated) else 130)
