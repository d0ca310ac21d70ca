"""Optuna plumbing for `lab tune`: storages, samplers, pruners, and opening a shared study.

A study lives in an Optuna RDB storage — ``sqlite:///runs/optuna.db`` by default (one file in
write-ahead-log mode, with its ``-wal`` and ``-shm`` companions beside it; nothing to start)
or any SQLAlchemy URL such as ``postgresql://user@host/db``, which lets many
`lab tune` processes on many machines work on one study. Opening is create-or-load
(``load_if_exists``), so re-running a command resumes its study. What a study optimises (the
objective metric, its direction, the `[search]` table and the base experiment config) is
stored in the study's user attributes when it is created, so that `--report` needs only the
study name and storage, and a worker started with a different objective or search space is
refused instead of silently mixing incomparable trials.

Trials of a killed process are caught by Optuna's heartbeat: a trial whose heartbeat stops
for `GRACE_PERIOD_S` is marked failed and re-queued once with the same parameters.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import random
import sqlite3
import time
import warnings
from pathlib import Path
from typing import Any

import optuna
import sqlalchemy.exc
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

from lab.server.errors import ParameterError

log = logging.getLogger(__name__)

DEFAULT_STORAGE = "sqlite:///runs/optuna.db"
SAMPLERS = ("tpe", "random", "cmaes")
PRUNERS = ("median", "halving", "none")
HEARTBEAT_INTERVAL_S = 20
GRACE_PERIOD_S = 60

# Study user attributes written at creation (see `open_study`).
ATTR_OBJECTIVE = "objective"
ATTR_SPACE = "search_space"
ATTR_BASE_CONFIG = "base_config"
ATTR_EXPERIMENT = "experiment"


def storage_url(url: str) -> str:
    """Normalise a storage URL: a bare ``postgresql://`` uses whichever PostgreSQL driver is
    installed (SQLAlchemy would insist on psycopg 3), and a SQLite file's folder is created."""
    if url.startswith(("postgresql://", "postgres://")):
        scheme, rest = url.split("://", 1)
        if importlib.util.find_spec("psycopg") is None:
            if importlib.util.find_spec("psycopg2") is None:
                raise ParameterError(
                    "storage", "a PostgreSQL URL needs a driver: pip install psycopg2-binary"
                )
            return f"postgresql+psycopg2://{rest}"
        return f"postgresql+psycopg://{rest}" if scheme == "postgres" else url
    path = _sqlite_file(url)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
    return url


def _sqlite_file(url: str) -> Path | None:
    """The file of a ``sqlite:///PATH`` URL; None for an in-memory or non-SQLite storage."""
    if url.startswith("sqlite:///") and url != "sqlite:///:memory:":
        return Path(url.removeprefix("sqlite:///"))
    return None


def make_storage(url: str) -> RDBStorage:
    """An RDB storage with heartbeats, so that trials of a killed worker do not stay RUNNING."""
    engine_kwargs: dict[str, Any] = {}
    if url.startswith("sqlite"):
        # several worker processes share one file: wait for the write lock instead of failing
        engine_kwargs["connect_args"] = {"timeout": 60}
        _write_ahead_log(url)
    else:
        engine_kwargs["pool_pre_ping"] = True
    for _ in range(2):
        try:
            return _rdb_storage(url, engine_kwargs)
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError):
            # workers started together on a fresh database race to create Optuna's tables
            time.sleep(0.5 + random.random())
    return _rdb_storage(url, engine_kwargs)


def _write_ahead_log(url: str) -> None:
    """Put a SQLite file in WAL mode (it stays so): a commit then never waits for readers. In
    the default rollback journal two workers failing their trials at once after a SIGTERM
    could each wait on the other's lock (one committing, one reading) past every timeout."""
    path = _sqlite_file(url)
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with contextlib.closing(sqlite3.connect(path, timeout=60)) as db:
        db.execute("PRAGMA journal_mode=WAL")


def _rdb_storage(url: str, engine_kwargs: dict[str, Any]) -> RDBStorage:
    """Open the storage; errors other than the table-creation race become one-line ValueErrors."""
    try:
        with warnings.catch_warnings():  # heartbeats are marked experimental, for years now
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return RDBStorage(
                storage_url(url),
                engine_kwargs=engine_kwargs,
                heartbeat_interval=HEARTBEAT_INTERVAL_S,
                grace_period=GRACE_PERIOD_S,
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1),
            )
    except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError):
        raise
    except ImportError as err:
        raise ParameterError("storage", f"{url}: {err}") from err
    except Exception as err:  # SQLAlchemy's errors: bad URL, unreachable server, auth
        raise ParameterError("storage", f"{url}: cannot open the storage: {err}") from err


def make_sampler(name: str, seed: int | None, startup_trials: int) -> optuna.samplers.BaseSampler:
    """``tpe`` | ``random`` | ``cmaes``, seeded; TPE and CMA-ES sample randomly for the first
    ``startup_trials`` trials, as RL Zoo does, before modelling the results."""
    if name == "tpe":
        return optuna.samplers.TPESampler(
            n_startup_trials=startup_trials, seed=seed, multivariate=True
        )
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "cmaes":
        if importlib.util.find_spec("cmaes") is None:
            raise ParameterError("sampler", "cmaes needs the cmaes package: pip install cmaes")
        return optuna.samplers.CmaEsSampler(
            n_startup_trials=startup_trials,
            seed=seed,
            warn_independent_sampling=False,
            independent_sampler=optuna.samplers.RandomSampler(seed=seed),
        )
    raise ParameterError("sampler", f"must be one of {', '.join(SAMPLERS)}, got {name!r}")


def make_pruner(name: str, startup_trials: int) -> optuna.pruners.BasePruner:
    """``median`` (stop a trial below the median of earlier trials at the same step, after
    ``startup_trials`` trials), ``halving`` (successive halving) or ``none``."""
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=startup_trials, n_warmup_steps=0)
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(reduction_factor=3)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise ParameterError("pruner", f"must be one of {', '.join(PRUNERS)}, got {name!r}")


def open_study(
    name: str,
    storage: str | RDBStorage,
    *,
    direction: str,
    attrs: dict[str, Any],
    sampler: optuna.samplers.BaseSampler | None = None,
    pruner: optuna.pruners.BasePruner | None = None,
) -> optuna.Study:
    """Create the study, or load it if it exists and was made for the same objective and
    search space (``attrs[ATTR_OBJECTIVE]``, ``attrs[ATTR_SPACE]``); raises ValueError if not."""
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        direction=direction,
        sampler=sampler,
        pruner=pruner,
        load_if_exists=True,
    )
    stored = study.user_attrs
    if not stored:
        for key, value in attrs.items():
            study.set_user_attr(key, value)
        log.info("created study %r (%s %s)", name, direction, attrs.get(ATTR_OBJECTIVE))
        return study
    if study.direction.name.lower() != direction:
        raise ValueError(f"study {name!r} was created to {study.direction.name.lower()}")
    for key, what in ((ATTR_OBJECTIVE, "objective"), (ATTR_SPACE, "[search] table")):
        if key in attrs and stored.get(key) != attrs[key]:
            raise ValueError(
                f"study {name!r} was created with a different {what} "
                f"({stored.get(key)!r}); use another study name"
            )
    log.info("resuming study %r: %d trials so far", name, len(study.trials))
    return study


def load_study(name: str, storage: str) -> optuna.Study:
    """Load an existing study (for reports); a missing one is a ValueError listing the
    studies that the storage does hold. A SQLite file that does not exist is not created."""
    sqlite_file = storage.startswith("sqlite:///") and storage != "sqlite:///:memory:"
    if sqlite_file and not Path(storage.removeprefix("sqlite:///")).is_file():
        raise ParameterError("study", f"no such study {name!r} ({storage}: no such file)")
    store = make_storage(storage)
    names = optuna.get_all_study_names(store)
    if name not in names:
        held = ", ".join(sorted(names)) or "none"
        raise ParameterError(
            "study", f"no such study {name!r} in {storage} (studies there: {held})"
        )
    return optuna.load_study(study_name=name, storage=store)
