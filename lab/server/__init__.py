"""lab.server — the experiment engine: configs, runs on disk, training workers, checkpoints,
metrics and evaluation. The UI, the CLI and `lab tune` use only the names exported here
(docs/INTERFACES.md). Knows nothing of viser.
"""

from lab.server.background import LatestOnly
from lab.server.checkpoint import (
    checkpoint_config,
    checkpoint_observation,
    device_choices,
    load_checkpoint,
    load_policy,
)
from lab.server.config import ConfigError, ExperimentConfig, load_config, train_device
from lab.server.eval_sets import EVAL_SETS, EvalSet, eval_set
from lab.server.evaluate import SPIN_TURNS, EvalResult, evaluate
from lab.server.export import export_onnx
from lab.server.fan import Fan, trajectory_fan
from lab.server.jobs import Job, JobManager
from lab.server.metrics_io import MetricTail
from lab.server.planners import is_planner_file, read_planner
from lab.server.plotting import plot_runs
from lab.server.policies import (
    ShippedPolicy,
    resolve_policy,
    shipped_policies,
    shipped_policy,
    trained_world,
)
from lab.server.progress import Progress, TrainHooks, TrainingDiverged, TrainResult
from lab.server.run_status import (
    LIVE_STATUSES,
    RESUMABLE_STATUSES,
    TERMINAL_STATUSES,
    RunStatus,
)
from lab.server.runs import Run, create_run, create_runs, find_runs, list_runs, sanitize_name
from lab.server.seed_training import train_batched
from lab.server.stress import GridSpec, Rollouts, StressMap, goal_map, rollouts, stress_map
from lab.server.training import train_config, train_run

__all__ = [
    "EVAL_SETS",
    "LIVE_STATUSES",
    "RESUMABLE_STATUSES",
    "SPIN_TURNS",
    "TERMINAL_STATUSES",
    "ConfigError",
    "EvalResult",
    "EvalSet",
    "ExperimentConfig",
    "Fan",
    "GridSpec",
    "Job",
    "JobManager",
    "LatestOnly",
    "MetricTail",
    "Progress",
    "Rollouts",
    "Run",
    "RunStatus",
    "ShippedPolicy",
    "StressMap",
    "TrainHooks",
    "TrainResult",
    "TrainingDiverged",
    "checkpoint_config",
    "checkpoint_observation",
    "create_run",
    "create_runs",
    "device_choices",
    "eval_set",
    "evaluate",
    "export_onnx",
    "find_runs",
    "goal_map",
    "is_planner_file",
    "list_runs",
    "load_checkpoint",
    "load_config",
    "load_policy",
    "plot_runs",
    "read_planner",
    "resolve_policy",
    "rollouts",
    "sanitize_name",
    "shipped_policies",
    "shipped_policy",
    "stress_map",
    "train_batched",
    "train_config",
    "train_device",
    "train_run",
    "trained_world",
    "trajectory_fan",
]
