"""What the headless CLI (`lab train | eval | runs | policies`) does, with tqdm progress bars.

lab/cli.py only parses arguments and calls these; they raise ValueError/FileNotFoundError with
one-line messages for anything the user can fix — a bad argument as a ParameterError naming the
parameter, which the CLI words by its flag (lab/cli_errors.py).
"""

from __future__ import annotations

import logging
import math
import time
import tomllib
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from lab.server import eval_sets
from lab.server.checkpoint import checkpoint_config, load_policy
from lab.server.config import ExperimentConfig, load_config
from lab.server.errors import ParameterError
from lab.server.evaluate import evaluate
from lab.server.jobs import JobManager
from lab.server.policies import describe_observation, resolve_policy, shipped_policies
from lab.server.progress import Progress, TrainHooks, TrainingDiverged
from lab.server.recipes import DEFAULT_ALGO, recipe, world_table
from lab.server.run_status import TERMINAL_STATUSES, RunStatus
from lab.server.runs import Run, create_runs, find_runs, list_runs
from lab.server.seed_training import train_batched
from lab.server.trainable import check_group_memory
from lab.server.training import train_run

log = logging.getLogger(__name__)


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """`key=value` strings → {dotted key: value}; values are read as TOML (else as a string)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ParameterError("overrides", f"expected key=value, got {pair!r}")
        try:
            out[key.strip()] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = text.strip()
    return out


def _postfix(p: Progress) -> dict[str, str]:
    post = {"sps": f"{p.steps_per_s:.0f}"}
    if p.mean_return is not None:
        post["ret"] = f"{p.mean_return:.1f}"
    if p.last_eval is not None and math.isnan(p.last_eval["success_rate"]):  # Gymnasium env
        post["eval_ret"] = f"{p.last_eval['mean_return']:.1f}"
    elif p.last_eval is not None:
        post["success"] = f"{p.last_eval['success_rate']:.2f}"
    elif p.success_rate is not None:
        post["train_success"] = f"{p.success_rate:.2f}"
    return post


def _bar(run: Run, position: int = 0) -> tqdm:
    total = run.config.train.total_steps
    return tqdm(total=total, desc=run.id, unit="step", position=position, dynamic_ncols=True)


def _update(bar: tqdm, p: Progress) -> None:
    bar.n = min(p.step, bar.total)
    bar.set_postfix(_postfix(p), refresh=False)
    bar.refresh()


def train_cli(
    experiment: str | None,
    *,
    seeds: int = 1,
    name: str | None = None,
    resume: str | None = None,
    runs_dir: str = "runs",
    jobs: int = 1,
    overrides: list[str] | None = None,
    world: str | None = None,
    algo: str | None = None,
    batched: bool = False,
) -> list[dict[str, Any]]:
    """`lab train`: new runs from an experiment file, or from the default recipe on `world`
    (`algo`'s recipe if given), or `resume` (a run, its path or a group).

    ``batched`` (or ``train.batched_seeds`` in the config) trains the seeds in one batched
    learner (lab.server.seed_training); a new group records it as ``train.batched_seeds``, so
    resuming the group batches it again. Every argument is checked before a run folder is
    made, so a bad flag leaves no folder."""
    if jobs < 1:
        raise ParameterError("jobs", f"must be >= 1, got {jobs}")
    if resume is not None:
        if experiment is not None or seeds != 1 or overrides or world or algo:
            conflicts = ("experiment", "world", "algo", "seeds", "overrides")
            raise ParameterError(
                "resume", "cannot be combined with {}, {}, {}, {} or {}", conflicts
            )
        runs = find_runs(resume, runs_dir)
        batched = batched or all(r.config.train.batched_seeds for r in runs)
    else:
        changes = parse_overrides(overrides or [])
        if batched:
            changes["train.batched_seeds"] = True
        cfg = _experiment(experiment, world, algo)
        if changes:
            cfg = cfg.with_overrides(changes)
        batched = cfg.train.batched_seeds
        if batched and jobs != 1:
            raise ParameterError("jobs", "batched seeds train in one process; leave it at 1")
        if batched and seeds > 1:
            check_group_memory(cfg, seeds)
        runs = create_runs(cfg, seeds=seeds, name=name, runs_dir=runs_dir)
    if batched and len(runs) > 1:
        return _train_batched_here(runs, resume is not None)
    if jobs == 1 or len(runs) == 1:
        return [_train_here(run, resume is not None) for run in runs]
    return _train_in_workers(runs, resume is not None, jobs, runs_dir)


def _experiment(experiment: str | None, world: str | None, algo: str | None) -> ExperimentConfig:
    """The config `lab train` was asked for: an experiment file, or a recipe on a world."""
    if experiment is not None:
        if world is not None or algo is not None:
            given = "world" if world is not None else "algo"
            raise ParameterError(
                given, "cannot be combined with {}: give one of the two", ["experiment"]
            )
        cfg = load_config(experiment)
        return cfg if cfg.name is not None else cfg.with_overrides({"name": Path(experiment).stem})
    if world is None:
        if algo is not None:
            raise ParameterError("algo", "needs {} (or give {} instead)", ["world", "experiment"])
        raise ParameterError(
            "experiment", "missing: give it, {} (a recipe on it) or {} (a run)", ["world", "resume"]
        )
    table = world_table(world)
    name = f"{algo or DEFAULT_ALGO}-{Path(world).stem}"
    return recipe(algo or DEFAULT_ALGO, table).with_overrides({"name": name})


def _summary(run: Run) -> dict[str, Any]:
    st = run.status()
    best = run.best_eval()
    return {
        "run": run.id,
        "path": str(run.path),
        "status": st.get("status"),
        "step": st.get("step"),
        "best_success_rate": None if best is None else best["success_rate"],
        "best_mean_return": None if best is None else best["mean_return"],
        "error": st.get("error"),
    }


def _train_here(run: Run, resume: bool) -> dict[str, Any]:
    with _bar(run) as bar:
        hooks = TrainHooks(on_progress=lambda p: _update(bar, p))
        try:
            train_run(run, resume=resume, hooks=hooks)
        except TrainingDiverged as err:
            log.error("%s: %s", run.id, err)
    return _summary(run)


def _train_batched_here(runs: list[Run], resume: bool) -> list[dict[str, Any]]:
    """The runs' seeds in one batched learner here, one progress bar per run."""
    bars = {run.id: _bar(run, position=i) for i, run in enumerate(runs)}
    try:
        hooks = TrainHooks(on_progress=lambda p: _update(bars[p.run_id], p))
        train_batched(runs, resume=resume, hooks=hooks)
    finally:
        for bar in bars.values():
            bar.close()
    return [_summary(r) for r in runs]


def _train_in_workers(runs: list[Run], resume: bool, jobs: int, runs_dir: str) -> list[dict]:
    pending = list(runs)
    bars: dict[str, tqdm] = {}
    with JobManager(runs_dir) as jm:
        while pending or any(j.status not in TERMINAL_STATUSES for j in jm.jobs()):
            live = [j for j in jm.jobs() if j.status not in TERMINAL_STATUSES]
            while pending and len(live) < jobs:
                run = pending.pop(0)
                job = jm.resume_run(run) if resume else jm.start_run(run)
                bars[run.id] = _bar(run, position=len(bars))
                live.append(job)
            for job in jm.jobs():
                _update(bars[job.id], job.progress)
                if job.error and job.status in (RunStatus.FAILED, RunStatus.DIVERGED):
                    log.error("%s %s: %s", job.id, job.status, job.error.strip().splitlines()[-1])
                    job.error = None
            time.sleep(0.25)
        for job in jm.jobs():
            _update(bars[job.id], job.progress)
    for bar in bars.values():
        bar.close()
    return [_summary(r) for r in runs]


def eval_cli(
    policy: str,
    *,
    worlds: list[str] | None,
    episodes: int,
    seed: int,
    num_envs: int = 32,
    runs_dir: str = "runs",
    device: str | None = None,
    eval_set: str | None = None,
    lidar_noise: float | None = None,
    speed_error: float | None = None,
) -> dict[str, Any]:
    """`lab eval`: the JSON metrics of a policy (`resolve_policy`: a checkpoint, a run's
    best/latest checkpoint, or a shipped policy by name), evaluated on the env it was trained
    on — in ``worlds``, or on the named held-out set ``eval_set`` (lab.server.eval_sets: its
    worlds and the settings it imposes), with the LiDAR noise (m) and speed error (a fraction)
    replaced where given; a metric that does not apply (NaN: the navigation metrics of a
    Gymnasium env) is None, JSON's null."""
    if eval_set is not None and worlds:
        raise ParameterError("eval_set", "give either worlds or an eval set, not both")
    chosen = None if eval_set is None else eval_sets.eval_set(eval_set)  # checked first
    path = resolve_policy(policy, runs_dir)
    cfg: ExperimentConfig = checkpoint_config(path)
    if chosen is not None:
        cfg, worlds = chosen.configure(cfg), chosen.worlds()
    cfg = eval_sets.perturb(cfg, lidar_noise=lidar_noise, speed_error=speed_error)
    res = evaluate(load_policy(path), worlds or None, episodes=episodes, seed=seed, config=cfg,
                   num_envs=num_envs, device=device)  # fmt: skip
    return {k: None if _is_nan(v) else v for k, v in res.to_dict().items()}


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def runs_table(runs_dir: str = "runs") -> pd.DataFrame:
    """`lab runs`: one row per run with status, progress and best evaluation success rate
    (NaN for a Gymnasium env's runs, whose "world" column is the env id)."""
    rows = []
    for run in list_runs(runs_dir):
        st = run.status()
        best = run.best_eval()
        try:
            cfg = run.config
            algo, world = cfg.algo.name, cfg.env.id or cfg.world.preset or "custom"
        except ValueError as err:  # e.g. made by a version whose hyper-parameters differ
            log.warning("%s: unreadable config: %s", run.id, err)
            algo = world = "?"
        rows.append(
            {
                "run": run.id,
                "group": run.group,
                "status": st.get("status"),
                "step": st.get("step", 0),
                "total_steps": st.get("total_steps"),
                "algo": algo,
                "world": world,
                "best_success": None if best is None else round(best["success_rate"], 3),
            }
        )
    return pd.DataFrame(rows)


def policies_table() -> str:
    """`lab policies`: one line per shipped policy — its names, the world it was trained on,
    algorithm and training steps, held-out success (episodes, on which set), what it observes,
    and its file (or where it is missing), left-aligned columns under a header."""
    rows = [("policy", "world", "algo", "held-out success", "observation", "file")]
    for p in shipped_policies():
        h = p.heldout
        rows.append(
            (
                p.name + "".join(f" ({alias})" for alias in p.aliases),
                p.world,
                f"{p.algo} {p.steps / 1000:g}k" if p.steps else f"{p.algo} (planner)",
                f"{h['success_rate']:.1%} of {h['episodes']} ({Path(h['eval_set']).name})",
                describe_observation(p.observation),
                p.path.name if p.available else f"MISSING {p.path}",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]) - 1)]
    return "\n".join(
        "  ".join([*(c.ljust(w) for c, w in zip(row, widths, strict=False)), row[-1]])
        for row in rows
    )
