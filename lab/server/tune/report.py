"""`lab tune --report`: the best trials as a table, parameter importances, and best.toml.

Everything is read from the study's storage — the same SQLite file or PostgreSQL database
that optuna-dashboard opens — so a report needs only the study name and the storage URL:
the base experiment config and the search space were stored with the study when it was
created. ``best.toml`` is that base config with the best trial's parameters and its seed
(``train.seed``) applied, written by the engine's own `to_toml`, so `lab train best.toml`
trains it directly and repeats that trial exactly.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import optuna
import pandas as pd
from optuna.trial import FrozenTrial, TrialState

from lab.server import ExperimentConfig
from lab.server.fsio import atomic_write_text
from lab.server.tune.search_space import SearchSpace
from lab.server.tune.study import ATTR_BASE_CONFIG, ATTR_OBJECTIVE, ATTR_SPACE, load_study

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TuneReport:
    """What `--report` shows: trial counts, the top trials, and parameter importances."""

    study: str
    objective: str
    direction: str
    counts: dict[str, int]  # trial state name -> number of trials
    best: pd.DataFrame  # top completed trials, best first
    importances: dict[str, float]  # parameter -> importance (sums to 1); {} if too few trials
    importance_note: str | None  # why importances are missing, if they are

    def format(self) -> str:
        """The report as text: a header line, the table, the importances."""
        counts = ", ".join(f"{k.lower()} {v}" for k, v in self.counts.items() if v)
        lines = [
            f"study {self.study!r}: {self.direction} {self.objective}; trials: {counts or 'none'}"
        ]
        if self.best.empty:
            lines.append("no completed trials yet")
        else:
            with pd.option_context("display.width", 200, "display.max_columns", 50):
                lines += ["", "best trials:", self.best.to_string(index=False)]
        lines += ["", "parameter importances:"]
        if self.importances:
            width = max(len(k) for k in self.importances)
            lines += [f"  {k:<{width}}  {v:.3f}" for k, v in self.importances.items()]
        else:
            lines.append(f"  ({self.importance_note})")
        return "\n".join(lines)


def study_report(name: str, storage: str, top: int = 10) -> TuneReport:
    """Build the report of study ``name`` in ``storage``."""
    study = load_study(name, storage)
    trials = study.get_trials(deepcopy=False)
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    counts = {s.name: sum(1 for t in trials if t.state == s) for s in TrialState}
    importances, note = _importances(study, trials)
    return TuneReport(
        study=name,
        objective=str(study.user_attrs.get(ATTR_OBJECTIVE, "value")),
        direction=study.direction.name.lower(),
        counts=counts,
        best=_best_table(trials, maximize, top),
        importances=importances,
        importance_note=note,
    )


def _best_table(trials: list[FrozenTrial], maximize: bool, top: int) -> pd.DataFrame:
    scored = [
        t
        for t in trials
        if t.state == TrialState.COMPLETE and t.value is not None and math.isfinite(t.value)
    ]
    scored.sort(key=lambda t: t.value, reverse=maximize)
    rows = []
    for t in scored[:top]:
        duration = (t.datetime_complete - t.datetime_start).total_seconds()
        rows.append(
            {
                "trial": t.number,
                "value": t.value,
                **t.params,
                "duration_s": round(duration, 1),
                "run": t.user_attrs.get("run_id", ""),
            }
        )
    return pd.DataFrame(rows)


def _importances(
    study: optuna.Study, trials: list[FrozenTrial]
) -> tuple[dict[str, float], str | None]:
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if len(complete) < 2:
        return {}, f"need at least 2 completed trials, have {len(complete)}"
    try:
        return dict(optuna.importance.get_param_importances(study)), None
    except (ValueError, RuntimeError) as err:
        return {}, f"cannot compute: {err}"


def best_config(name: str, storage: str) -> tuple[ExperimentConfig, FrozenTrial, str]:
    """The config the study's best trial trained with (the base config, its parameters and its
    seed), that trial, and the objective's name."""
    study = load_study(name, storage)
    if not any(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False)):
        raise ValueError(f"study {name!r} has no completed trial yet: nothing to write")
    best = study.best_trial
    base = study.user_attrs.get(ATTR_BASE_CONFIG)
    if base is None:
        raise ValueError(f"study {name!r} was not created by lab tune (no base config stored)")
    if "seed" not in best.user_attrs:
        raise ValueError(f"trial {best.number} of study {name!r} has no seed (not run by lab tune)")
    space = SearchSpace.from_table(study.user_attrs[ATTR_SPACE])
    overrides = {**space.decode(best.params), "train.seed": best.user_attrs["seed"]}
    cfg = ExperimentConfig.from_dict(base).with_overrides(overrides)
    return cfg, best, str(study.user_attrs.get(ATTR_OBJECTIVE, "value"))


def write_best_config(name: str, storage: str, path: str | Path) -> Path:
    """Write ``best.toml`` for study ``name`` (atomically) and return its path."""
    cfg, best, objective = best_config(name, storage)
    path = Path(path)
    header = (
        f"# Best trial {best.number} of study {name!r}: "
        f"{objective} = {best.value:.6g}\n"
        f"# (its parameters and its train.seed = {cfg.train.seed}, so `lab train` on this file "
        f"repeats it; its run: {best.user_attrs.get('run_id', '?')})\n"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, header + cfg.to_toml())
    log.info("wrote %s (trial %d, value %.6g)", path, best.number, best.value)
    return path
