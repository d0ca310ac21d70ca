"""One Optuna trial = one training run of the engine, scored by its evaluations.

The trial's parameters are applied to the base experiment config as dotted-key overrides, the
seed is ``base seed + trial number`` (so a trial is reproducible from its number alone), and
the run is trained in-process with the same `train_run` that `lab train` uses, in its own run
folder under runs/ (``<study>-t<number>``, linked from the trial's user attributes). Every
evaluation is reported to Optuna at its env step and the pruner may stop the run there. A run
whose loss diverges (`TrainingDiverged`) is pruned, not failed, with ``diverged`` recorded.
The trial's value is the objective metric of the final evaluation.

``time_to_success`` instead minimises wall-clock: the run stops at its first evaluation whose
success rate reaches ``train.stop_at_success`` (0.9 when the experiment sets none), and the
trial's value is the training wall-clock in seconds until then (pauses excluded, the
evaluations on the way included — they are part of what a run costs). A trial that never gets
there is worth its whole training time divided by (best success / threshold), so it ranks
behind every trial that reached the threshold sooner than it trained, and closer misses rank
ahead of wide ones. Such trials report no intermediate values: the pruner has nothing to cut.
"""

from __future__ import annotations

import logging
import math
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna

from lab.server import ExperimentConfig, TrainHooks, TrainingDiverged, create_run, train_run
from lab.server.errors import ParameterError
from lab.server.signals import SigtermGate
from lab.server.tune.search_space import SearchSpace

log = logging.getLogger(__name__)

# Evaluation metrics a study can optimise, with their direction.
OBJECTIVES: dict[str, str] = {
    "success_rate": "maximize",
    "spl": "maximize",
    "mean_return": "maximize",
    "collision_rate": "minimize",
    "timeout_rate": "minimize",
    # training wall-clock seconds to the first evaluation at or above train.stop_at_success
    "time_to_success": "minimize",
}
TIME_TO_SUCCESS = "time_to_success"
DEFAULT_SUCCESS_THRESHOLD = 0.9  # time_to_success's threshold when train.stop_at_success is unset
DEFAULT_OBJECTIVE = "success_rate"
# What a Gymnasium env's evaluations measure (its navigation metrics are NaN); the first is
# its default objective.
GYM_OBJECTIVES = ("mean_return", "timeout_rate")


def default_objective(config: ExperimentConfig) -> str:
    """success_rate for the navigation env, mean_return for a Gymnasium env."""
    return GYM_OBJECTIVES[0] if config.is_gym else DEFAULT_OBJECTIVE


def check_objective(metric: str, config: ExperimentConfig) -> str:
    """The direction of ``metric`` (see `direction_of`); ValueError for a metric the config's
    env does not measure (a Gymnasium env has no success rate, collisions or SPL)."""
    direction = direction_of(metric)
    if config.is_gym and metric not in GYM_OBJECTIVES:
        raise ParameterError(
            "objective",
            f"{metric} is not measured on Gymnasium env {config.env.id!r} "
            f"(use {' or '.join(GYM_OBJECTIVES)})",
        )
    return direction


def direction_of(metric: str) -> str:
    """``"maximize"`` or ``"minimize"`` for an objective metric; ValueError for unknown ones."""
    if metric not in OBJECTIVES:
        raise ParameterError(
            "objective",
            f"must be one of {', '.join(OBJECTIVES)} (an evaluation metric), got {metric!r}",
        )
    return OBJECTIVES[metric]


@dataclass
class TrialObjective:
    """The callable handed to ``study.optimize``; holds what every trial shares."""

    config: ExperimentConfig
    space: SearchSpace
    metric: str
    study_name: str
    base_seed: int
    runs_dir: Path
    session: str
    #: Where a SIGTERM may raise: opened around training, closed around each report to Optuna.
    sigterm: SigtermGate = field(default_factory=SigtermGate)

    def __call__(self, trial: optuna.Trial) -> float:
        params = self.space.sample(trial)
        seed = self.base_seed + trial.number
        trial.set_user_attr("seed", seed)
        trial.set_user_attr("session", self.session)
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        timed = self.metric == TIME_TO_SUCCESS
        overrides = {**params, "train.seed": seed}
        if timed and self.config.train.stop_at_success is None:
            overrides["train.stop_at_success"] = DEFAULT_SUCCESS_THRESHOLD
        cfg = self.config.with_overrides(overrides)
        run = create_run(cfg, name=f"{self.study_name}-t{trial.number:04d}", runs_dir=self.runs_dir)
        trial.set_user_attr("run_id", run.id)
        trial.set_user_attr("run_dir", str(Path(run.path).resolve()))
        pruned_at: list[int] = []
        clock = _SuccessClock(cfg.train.stop_at_success or DEFAULT_SUCCESS_THRESHOLD)

        def on_eval(step: int, metrics: dict[str, Any]) -> bool:
            if timed:
                clock.observe(metrics)
                return True
            value = metrics.get(self.metric)
            if value is None or not math.isfinite(value):
                return True
            with self.sigterm.closed():
                trial.report(float(value), step)
                prune = trial.should_prune()
            if prune:
                pruned_at.append(step)
                return False
            return True

        try:
            with self.sigterm.open():
                result = train_run(run, hooks=TrainHooks(on_eval=on_eval))
        except TrainingDiverged as err:
            trial.set_user_attr("diverged", True)
            trial.set_user_attr("diverged_step", int(err.step))
            trial.set_user_attr("diverged_metric", str(err.metric))
            log.info(
                "trial %d diverged (%s) at step %d: pruned", trial.number, err.metric, err.step
            )
            raise optuna.TrialPruned(f"diverged at step {err.step}: {err.metric}") from None
        if pruned_at:
            trial.set_user_attr("pruned_at_step", pruned_at[0])
            raise optuna.TrialPruned(f"pruned at step {pruned_at[0]}")
        if result.last_eval is None:
            raise RuntimeError(f"run {run.id} finished without an evaluation")
        if timed:
            trial.set_user_attr("reached_success", clock.reached_s is not None)
            return clock.value(result.wall_s)
        return float(result.last_eval[self.metric])


@dataclass
class _SuccessClock:
    """Follows a time_to_success trial's evaluations (each row carries the run's elapsed_s)."""

    threshold: float
    reached_s: float | None = None
    best: float = 0.0

    def observe(self, metrics: dict[str, Any]) -> None:
        success = float(metrics["success_rate"])
        self.best = max(self.best, success)
        if self.reached_s is None and success >= self.threshold:
            self.reached_s = float(metrics["elapsed_s"])

    def value(self, trained_s: float) -> float:
        """Seconds to the threshold; a run that never reached it: its training time scaled up
        by how far it fell short (see the module docstring)."""
        if self.reached_s is not None:
            return self.reached_s
        return trained_s * self.threshold / max(self.best, 1e-3)
