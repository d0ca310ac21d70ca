"""Policies by reference (`resolve_policy`), the shipped catalogue, and the commands that take
a policy by name: `lab policies`, `lab eval --policy NAME`, `lab export NAME`, `lab render
NAME`, and what each says when a policy is missing."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from lab.cli import main
from lab.server import (
    ExperimentConfig,
    create_run,
    create_runs,
    load_policy,
    resolve_policy,
    shipped_policies,
    shipped_policy,
)
from lab.server import policies as engine_policies
from lab.server.policies import CATALOGUE, shipped_dir
from tests.server.conftest import TINY

PACKAGE = Path(__file__).resolve().parents[2] / "lab" / "policies"
NAMES = ["generalist", "DWA", "cluttered", "empty", "escape", "moving", "random"]
FILES = {"DWA": "dwa.toml"}  # the planner; the networks are <name>.pt


def _run_with(runs: Path, name: str, *checkpoints: str, seeds: int = 1):
    """Run folder(s) named ``name`` (a group when ``seeds`` > 1) whose checkpoints are
    copies of the shipped cluttered file."""
    cfg = ExperimentConfig.from_dict(TINY)
    made = create_runs(cfg, seeds=seeds, name=name, runs_dir=runs) if seeds > 1 else None
    made = made or [create_run(cfg, name=name, runs_dir=runs)]
    for run in made:
        run.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        for file in checkpoints:
            shutil.copy(PACKAGE / "cluttered.pt", run.checkpoint_dir / file)
    return made


@pytest.fixture
def no_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An install that lost its policy files: the catalogue is there, no .pt is."""
    folder = tmp_path / "installed" / "policies"
    folder.mkdir(parents=True)
    shutil.copy(PACKAGE / CATALOGUE, folder / CATALOGUE)
    monkeypatch.setattr(engine_policies, "shipped_dir", lambda: folder)
    return folder


def test_shipped_policies_are_found_in_the_package_with_their_metadata() -> None:
    listed = shipped_policies()
    assert [p.name for p in listed] == NAMES  # the default first, then by name
    for p in listed:
        assert p.available and p.path == shipped_dir() / FILES.get(p.name, f"{p.name}.pt")
        assert p.world and p.heldout["success_rate"] > 0.9 and p.observation["size"] == 41
    assert listed[0].to_dict()["aliases"] == ["default"]
    assert json.loads(json.dumps([p.to_dict() for p in listed]))  # plain JSON


def test_a_shipped_name_or_default_resolves_to_the_package_file(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # no runs/ here, nothing relative to the source tree
    for name in NAMES:
        assert resolve_policy(name) == PACKAGE / FILES.get(name, f"{name}.pt")
    assert resolve_policy("default") == PACKAGE / "generalist.pt"


def test_a_file_a_run_folder_and_a_run_id_resolve_to_checkpoints(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    (best_run,) = _run_with(runs, "trained", "step_100.pt", "step_300.pt", "best.pt")
    (young,) = _run_with(runs, "young", "step_100.pt", "step_200.pt")
    file = young.checkpoint_dir / "step_100.pt"
    assert resolve_policy(file) == file and resolve_policy(str(file)) == file
    assert resolve_policy(best_run.path) == best_run.checkpoint_dir / "best.pt"
    assert resolve_policy("trained", runs) == best_run.checkpoint_dir / "best.pt"
    assert resolve_policy("young", runs) == young.checkpoint_dir / "step_200.pt"  # no best.pt


def test_a_group_of_one_resolves_and_a_group_of_several_is_refused(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _run_with(runs, "solo", "best.pt", seeds=1)
    group = _run_with(runs, "trio", "best.pt", seeds=3)
    assert resolve_policy("trio-s1", runs) == group[1].checkpoint_dir / "best.pt"
    with pytest.raises(ValueError, match=r"'trio' is a group of 3 runs \(trio-s0, trio-s1"):
        resolve_policy("trio", runs)


def test_shipped_names_come_before_run_ids_and_the_run_folder_still_works(tmp_path) -> None:
    runs = tmp_path / "runs"
    (run,) = _run_with(runs, "cluttered", "best.pt")
    assert run.id == "cluttered"
    assert resolve_policy("cluttered", runs) == PACKAGE / "cluttered.pt"
    assert resolve_policy(run.path, runs) == run.checkpoint_dir / "best.pt"


@pytest.mark.parametrize(
    ("ref", "error", "message"),
    [
        ("missing.pt", FileNotFoundError, "checkpoint not found: missing.pt"),
        ("runs/x/best.pt", FileNotFoundError, "checkpoint not found: runs/x/best.pt"),
        (
            "nope",
            FileNotFoundError,
            "policy 'nope': not a checkpoint file, a run folder, a run in runs/ nor a shipped "
            "policy (shipped: DWA, cluttered, default, empty, escape, generalist, moving, random)",
        ),
    ],
)
def test_a_reference_to_nothing_says_what_exists(ref, error, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(error) as caught:
        resolve_policy(ref)
    assert str(caught.value) == message


def test_a_run_without_checkpoints_says_so(tmp_path: Path) -> None:
    (run,) = _run_with(tmp_path / "runs", "fresh")
    with pytest.raises(FileNotFoundError, match=r"run fresh has no checkpoints yet .*resume it"):
        resolve_policy(run.path)
    with pytest.raises(ValueError, match=r"no shipped policy named 'nope' \(shipped: DWA, clutt"):
        shipped_policy("nope")


def test_a_missing_policy_file_names_the_file_and_how_to_get_it(no_files: Path) -> None:
    with pytest.raises(FileNotFoundError) as caught:
        resolve_policy("default")
    text = str(caught.value)
    assert f"shipped policy 'generalist': its file {no_files / 'generalist.pt'} is missing" in text
    assert "pip install --force-reinstall mapless-lab" in text
    assert "git checkout -- lab/policies/generalist.pt" in text
    assert not shipped_policies()[0].available


def test_a_missing_catalogue_is_an_error_naming_it(no_files: Path) -> None:
    (no_files / CATALOGUE).unlink()
    with pytest.raises(FileNotFoundError, match=r"no shipped policies: .*policies\.json is miss"):
        shipped_policies()


def test_lab_serve_refuses_to_start_without_its_policy(no_files: Path, capsys) -> None:
    """A lab that would open with nothing driving is an error before any server starts."""
    assert main(["serve", "--port", "0", "--world", "empty"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lab serve: error: shipped policy 'generalist': its file ")
    assert "is missing; reinstall" in err and err.count("\n") == 1


def test_lab_policies_lists_world_heldout_success_and_observation(capsys) -> None:
    assert main(["policies"]) == 0
    header, *rows = capsys.readouterr().out.splitlines()
    assert header.split()[:3] == ["policy", "world", "algo"] and "observation" in header
    assert [r.split()[0] for r in rows] == NAMES
    assert rows[0].startswith("generalist (default)  mixed, mixed_presets layouts  sac ")
    assert "of 200 (random_heldout)" in rows[0] and "98.0% of 200 (cluttered)" in rows[2]
    assert "95.5% of 200 (random_heldout)" in rows[6]
    assert rows[1].startswith("DWA  ") and " dwa (planner) " in rows[1] and "dwa.toml" in rows[1]
    assert all("41: 36 beams 360° 0.12–3.5 m, goal, previous action" in r for r in rows)
    assert main(["policies", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [p["name"] for p in listed] == NAMES
    assert listed[4]["world"] == "escape, random start/goal" and listed[4]["algo"] == "ppo"


def test_lab_policies_marks_a_missing_file(no_files: Path, capsys) -> None:
    assert main(["policies"]) == 0
    rows = capsys.readouterr().out.splitlines()[1:]
    assert all(f"MISSING {no_files}" in r for r in rows)


def test_commands_take_a_shipped_policy_by_name(tmp_path: Path, monkeypatch, capsys) -> None:
    import onnxruntime as ort

    monkeypatch.chdir(tmp_path)
    assert main(["eval", "--policy", "default", "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    assert main(["export", "default", "-o", "p.onnx"]) == 0
    obs = np.random.default_rng(0).uniform(-1, 1, size=(3, 41)).astype(np.float32)
    session = ort.InferenceSession("p.onnx", providers=["CPUExecutionProvider"])
    (actions,) = session.run(["action"], {"obs": obs})
    expected = load_policy(PACKAGE / "generalist.pt")(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-6)
    capsys.readouterr()
    args = ["--episodes", "1", "--every", "25", "--seed", "4"]
    assert main(["render", "cluttered", "-o", "c.gif", *args]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "c.gif"
    assert Path("c.gif").read_bytes()[:6] == b"GIF89a"


@pytest.mark.parametrize("command", ["eval --policy", "export", "render"])
def test_commands_fail_in_one_line_on_an_unknown_policy(command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = [*command.split(), "nope", *([] if command.startswith("eval") else ["-o", "x.out"])]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "policy 'nope': not a checkpoint file" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())
