"""Run folders: safe unique ids, seed groups, lookup, provenance and status."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from lab.server import Run, create_run, create_runs, find_runs, list_runs, sanitize_name


@pytest.mark.parametrize(
    ("name", "safe"),
    [("../../etc/passwd", "etc_passwd"), ("my run", "my_run"), ("..", "run"), ("a/b\\c", "a_b_c")],
)
def test_names_cannot_escape_runs_dir(name, safe):
    assert sanitize_name(name) == safe


def test_create_runs_makes_a_seed_group(tmp_path, tiny_config):
    runs = create_runs(tiny_config, seeds=3, name="grp", runs_dir=tmp_path)
    assert [r.id for r in runs] == ["grp-s0", "grp-s1", "grp-s2"]
    assert [r.seed for r in runs] == [0, 1, 2]
    assert {r.group for r in runs} == {"grp"}
    assert find_runs("grp", tmp_path) == runs
    assert find_runs("grp-s1", tmp_path) == [runs[1]]
    assert find_runs(runs[2].path, tmp_path) == [runs[2]]
    again = create_runs(tiny_config, seeds=2, name="grp", runs_dir=tmp_path)
    assert [r.id for r in again] == ["grp-2-s0", "grp-2-s1"]  # never overwrites
    assert len(list_runs(tmp_path)) == 5
    with pytest.raises(FileNotFoundError, match="no run or group named"):
        find_runs("../grp-s0", tmp_path)


def test_run_folder_contents(tmp_path, tiny_config):
    run = create_run(tiny_config, name="../evil", runs_dir=tmp_path)
    assert run.path.parent == tmp_path and run.id == "evil"
    assert run.config == tiny_config.resolved()
    meta = run.meta
    assert meta["versions"]["torch"] and meta["group"] == "evil"
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parents[2],
                          capture_output=True, text=True)  # fmt: skip
    if head.returncode == 0:  # a git checkout (as in development and CI): the commit is recorded
        assert re.fullmatch(r"[0-9a-f]{40}", meta["git"]["commit"]), meta["git"]
        assert isinstance(meta["git"]["dirty"], bool)
    else:
        assert meta["git"] is None
    assert run.status()["status"] == "created"
    assert run.checkpoints() == [] and run.latest_checkpoint() is None
    assert run.episodes().columns.tolist() == ["step", "env", "return", "length", "outcome"]
    assert run.best_eval() is None


def test_status_of_a_dead_owner_is_interrupted(tmp_path, tiny_config):
    run = create_run(tiny_config, runs_dir=tmp_path)
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    run.write_status(status="running")
    assert run.status()["status"] == "running"  # this process owns it and is alive
    st = run.status()
    st_path = run.path / "status.json"
    st_path.write_text(st_path.read_text().replace(str(st["pid"]), proc.stdout.strip()))
    assert Run(run.path).status()["status"] == "interrupted"


def test_not_a_run_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a run folder"):
        Run(tmp_path)
