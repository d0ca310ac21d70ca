"""What the headless CLI (`lab train | eval | runs`) does, with tqdm progress bars.

lab/cli.py only parses arguments and calls these; they raise ValueError/FileNotFoundError with
one-line messages for anything the user can fix.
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

from lab.server.checkpoint import checkpoint_config, load_policy
from lab.server.config import ExperimentConfig, load_config
from lab.server.evaluate import evaluate
from lab.server.jobs import TERMINAL, JobManager
from lab.server.progress import Progress, TrainHooks, TrainingDiverged
from lab.server.runs import Run, create_runs, find_runs, list_runs
from lab.server.training import train_run

log = logging.getLogger(__name__)


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """`key=value` strings → {dotted key: value}; values are read as TOML (else as a string)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set: expected key=value, got {pair!r}")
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
) -> list[dict[str, Any]]:
    """`lab train`: new runs from an experiment file, or `resume` (a run, its path or a group).

    Every argument is checked before a run folder is made, so a bad flag leaves no folder."""
    if jobs < 1:
        raise ValueError(f"--jobs: must be >= 1, got {jobs}")
    if resume is not None:
        if experiment is not None or seeds != 1 or overrides:
            raise ValueError("--resume takes no experiment file, --seeds or --set")
        runs = find_runs(resume, runs_dir)
    else:
        if experiment is None:
            raise ValueError("give an experiment file (or --resume RUN)")
        changes = parse_overrides(overrides or [])
        cfg = load_config(experiment)
        if changes:
            cfg = cfg.with_overrides(changes)
        if cfg.name is None:
            cfg = cfg.with_overrides({"name": Path(experiment).stem})
        runs = create_runs(cfg, seeds=seeds, name=name, runs_dir=runs_dir)
    if jobs == 1 or len(runs) == 1:
        return [_train_here(run, resume is not None) for run in runs]
    return _train_in_workers(runs, resume is not None, jobs, runs_dir)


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


def _train_in_workers(runs: list[Run], resume: bool, jobs: int, runs_dir: str) -> list[dict]:
    pending = list(runs)
    bars: dict[str, tqdm] = {}
    with JobManager(runs_dir) as jm:
        while pending or any(j.status not in TERMINAL for j in jm.jobs()):
            live = [j for j in jm.jobs() if j.status not in TERMINAL]
            while pending and len(live) < jobs:
                run = pending.pop(0)
                job = jm.resume_run(run) if resume else jm.start_run(run)
                bars[run.id] = _bar(run, position=len(bars))
                live.append(job)
            for job in jm.jobs():
                _update(bars[job.id], job.progress)
                if job.error and job.status in ("failed", "diverged"):
                    log.error("%s %s: %s", job.id, job.status, job.error.strip().splitlines()[-1])
                    job.error = None
            time.sleep(0.25)
        for job in jm.jobs():
            _update(bars[job.id], job.progress)
    for bar in bars.values():
        bar.close()
    return [_summary(r) for r in runs]


def eval_cli(
    policy_path: str,
    *,
    worlds: list[str] | None,
    episodes: int,
    seed: int,
    num_envs: int = 32,
    device: str | None = None,
) -> dict[str, Any]:
    """`lab eval`: the JSON metrics of a checkpoint (or a run folder's best/latest checkpoint),
    evaluated on the env it was trained on; a metric that does not apply (NaN: the navigation
    metrics of a Gymnasium env) is None, JSON's null."""
    path = Path(policy_path)
    if path.is_dir():
        run = Run(path)
        found = run.best_checkpoint() or run.latest_checkpoint()
        if found is None:
            raise FileNotFoundError(f"run {run.id} has no checkpoints yet")
        path = found
    cfg: ExperimentConfig = checkpoint_config(path)
    policy = load_policy(path)
    res = evaluate(policy, worlds or None, episodes=episodes, seed=seed, config=cfg,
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
