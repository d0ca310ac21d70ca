"""Runs on disk: one folder per training run under runs/, and the index over them.

A run folder holds the resolved config, provenance (meta.json), a status file, the metric CSVs
and the checkpoints (layout in docs/INTERFACES.md). Run ids are sanitised to [A-Za-z0-9._-] and
created with an exclusive mkdir, so two jobs never share a folder and no id escapes runs/.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import re
import subprocess
import time
from pathlib import Path
from typing import Any

import pandas as pd

from lab.server.config import ExperimentConfig, train_device
from lab.server.errors import ParameterError
from lab.server.fsio import atomic_write_json, atomic_write_text, read_json
from lab.server.metrics_io import (
    EPISODE_COLUMNS,
    EVAL_COLUMNS,
    TRAIN_BASE_COLUMNS,
    MetricTail,
    eval_rank,
    read_table,
)
from lab.server.run_status import LIVE_STATUSES, RunStatus
from lab.server.trainable import check_memory

TABLES = {"episodes": EPISODE_COLUMNS, "evals": EVAL_COLUMNS, "train": TRAIN_BASE_COLUMNS}
_STEP_FILE = re.compile(r"^step_(\d+)\.pt$")


def sanitize_name(name: str) -> str:
    """A safe folder name: [A-Za-z0-9._-] only, no leading/trailing dots, at most 80 chars."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name.strip()).strip("._-")[:80].strip("._-")
    return safe or "run"


class Run:
    """A handle on one run folder; every accessor reads the disk, so it is always current."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not (self.path / "config.toml").is_file():
            raise FileNotFoundError(f"not a run folder (no config.toml): {self.path}")
        self._config: ExperimentConfig | None = None

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Run) and self.path.resolve() == other.path.resolve()

    def __hash__(self) -> int:
        return hash(self.path.resolve())

    @property
    def id(self) -> str:
        return self.path.name

    @property
    def meta(self) -> dict[str, Any]:
        return read_json(self.path / "meta.json", {})

    @property
    def group(self) -> str:
        return self.meta.get("group", self.id)

    @property
    def seed(self) -> int:
        return self.config.train.seed

    @property
    def config(self) -> ExperimentConfig:
        """The run's resolved config (written once at creation, so read once per handle)."""
        if self._config is None:
            self._config = ExperimentConfig.from_toml(self.path / "config.toml", stored=True)
        return self._config

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    def status(self) -> dict[str, Any]:
        """status.json, with "interrupted" when it claims to be live but its process is gone."""
        st = read_json(self.path / "status.json", {"status": RunStatus.CREATED, "step": 0})
        if st.get("status") in LIVE_STATUSES and not _pid_alive(st.get("pid")):
            st["status"] = RunStatus.INTERRUPTED
        return st

    def write_status(self, **fields: Any) -> None:
        """Merge `fields` into status.json (atomically); records this process as the owner."""
        st = read_json(self.path / "status.json", {})
        st.update(fields, pid=os.getpid(), updated=time.time())
        atomic_write_json(self.path / "status.json", st)

    def checkpoints(self) -> list[tuple[int, Path]]:
        """(step, path) of every step checkpoint, ascending."""
        found = []
        if self.checkpoint_dir.is_dir():
            for p in self.checkpoint_dir.iterdir():
                m = _STEP_FILE.match(p.name)
                if m:
                    found.append((int(m.group(1)), p))
        return sorted(found)

    def latest_checkpoint(self) -> Path | None:
        ckpts = self.checkpoints()
        return ckpts[-1][1] if ckpts else None

    def best_checkpoint(self) -> Path | None:
        p = self.checkpoint_dir / "best.pt"
        return p if p.is_file() else None

    def tail(self, table: str) -> MetricTail:
        """An incremental reader of "episodes", "evals" or "train"."""
        return MetricTail(self._table_path(table), TABLES[table])

    def episodes(self) -> pd.DataFrame:
        return read_table(self._table_path("episodes"), EPISODE_COLUMNS)

    def evals(self) -> pd.DataFrame:
        return read_table(self._table_path("evals"), EVAL_COLUMNS)

    def train_log(self) -> pd.DataFrame:
        return read_table(self._table_path("train"), TRAIN_BASE_COLUMNS)

    def best_eval(self) -> dict[str, Any] | None:
        """The evaluation row best.pt holds: highest success rate, then mean return (earliest
        of equals)."""
        ev = self.evals()
        return None if ev.empty else max(ev.to_dict("records"), key=eval_rank)

    def _table_path(self, table: str) -> Path:
        if table not in TABLES:
            raise ValueError(f"unknown table {table!r} (allowed: {', '.join(TABLES)})")
        return self.path / f"{table}.csv"


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return not _is_zombie(pid)


def _is_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def create_run(
    config: ExperimentConfig,
    *,
    name: str | None = None,
    runs_dir: str | Path = "runs",
    group: str | None = None,
) -> Run:
    """Make a fresh run folder for `config` (seed = config.train.seed) and write its metadata.

    Refused first, leaving no folder behind: a `train.device` this machine lacks, an agent
    that would not fit in this machine's memory, and a `train.init_from` that names no
    checkpoint or one the config cannot start from."""
    train_device(config.train.device)
    check_memory(config)
    runs_dir = Path(runs_dir)
    if config.train.init_from is not None:
        # Imported here: lab.server.warm_start resolves the source with lab.server.policies,
        # which reads run folders through this module.
        from lab.server.warm_start import check_init_from

        check_init_from(config, runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    base = sanitize_name(name or config.name or time.strftime("run-%Y%m%d-%H%M%S"))
    path = _unique_dir(runs_dir, base)
    resolved = config.resolved()
    atomic_write_text(path / "config.toml", resolved.to_toml())
    (path / "checkpoints").mkdir()
    atomic_write_json(path / "meta.json", _provenance(path.name, group or path.name))
    run = Run(path)
    run.write_status(status=RunStatus.CREATED, step=0, total_steps=config.train.total_steps)
    return run


def create_runs(
    config: ExperimentConfig,
    *,
    seeds: int = 1,
    name: str | None = None,
    runs_dir: str | Path = "runs",
) -> list[Run]:
    """N runs of one config with seeds seed..seed+N-1, ids `<group>-s<seed>`, one group name."""
    if seeds < 1:
        raise ParameterError("seeds", f"must be >= 1, got {seeds}")
    runs_dir = Path(runs_dir)
    base = sanitize_name(name or config.name or time.strftime("run-%Y%m%d-%H%M%S"))
    group = base
    taken = {p.name for p in runs_dir.iterdir()} if runs_dir.is_dir() else set()
    k = 1
    while any(f"{group}-s{config.train.seed + i}" in taken for i in range(seeds)):
        k += 1
        group = f"{base}-{k}"
    runs = []
    for i in range(seeds):
        seed = config.train.seed + i
        cfg = config.with_overrides({"train.seed": seed}) if i else config
        runs.append(create_run(cfg, name=f"{group}-s{seed}", runs_dir=runs_dir, group=group))
    return runs


def _unique_dir(parent: Path, base: str) -> Path:
    k = 1
    while True:
        path = parent / (base if k == 1 else f"{base}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            k += 1


def list_runs(runs_dir: str | Path = "runs") -> list[Run]:
    """Every run folder under runs_dir, oldest first."""
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        return []
    runs = [Run(p) for p in runs_dir.iterdir() if (p / "config.toml").is_file()]
    return sorted(runs, key=lambda r: (r.meta.get("created", 0.0), r.id))


def find_runs(spec: str | Path, runs_dir: str | Path = "runs") -> list[Run]:
    """Resolve a run folder path, a run id, or a group name to its runs."""
    p = Path(spec)
    if (p / "config.toml").is_file():
        return [Run(p)]
    name = str(spec)
    if sanitize_name(name) == name:
        direct = Path(runs_dir) / name
        if (direct / "config.toml").is_file():
            return [Run(direct)]
        group = [r for r in list_runs(runs_dir) if r.group == name]
        if group:
            return group
    raise FileNotFoundError(f"no run or group named {name!r} (looked in {runs_dir}/)")


def _provenance(run_id: str, group: str) -> dict[str, Any]:
    versions = {}
    for pkg in ("mapless-lab", "torch", "numpy", "gymnasium", "pandas", "pydantic", "numba"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "id": run_id,
        "group": group,
        "created": time.time(),
        "created_iso": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "git": _git_version(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions,
    }


def _git_version() -> dict[str, Any] | None:
    """The commit of the source tree this package runs from, and whether it has local edits."""
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5
        )
        if commit.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "lab"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
