"""Hyper-parameter and reward-shaping search with Optuna: what `lab tune` runs.

``tune(TuneSettings(...))`` runs trials of a study (each one an in-process training run of the
engine, pruned on its intermediate evaluations) against an Optuna storage — a SQLite file by
default, or PostgreSQL so that many machines share one study. ``study_report`` and
``write_best_config`` read the results back from the same storage.
"""

from lab.server.tune.defaults import default_search_table
from lab.server.tune.experiment import TuneExperiment, check_space, load_experiment
from lab.server.tune.objective import OBJECTIVES
from lab.server.tune.progress import StudyProgress, format_duration
from lab.server.tune.report import TuneReport, best_config, study_report, write_best_config
from lab.server.tune.runner import TuneSettings, tune
from lab.server.tune.search_space import Param, SearchSpace, SearchSpaceError
from lab.server.tune.study import DEFAULT_STORAGE, PRUNERS, SAMPLERS

__all__ = [
    "DEFAULT_STORAGE",
    "OBJECTIVES",
    "PRUNERS",
    "SAMPLERS",
    "Param",
    "SearchSpace",
    "SearchSpaceError",
    "StudyProgress",
    "TuneExperiment",
    "TuneReport",
    "TuneSettings",
    "best_config",
    "check_space",
    "default_search_table",
    "format_duration",
    "load_experiment",
    "study_report",
    "tune",
    "write_best_config",
]
