"""experiments/nav/ship.py: a run's checkpoint becomes a shipped policy and its catalogue entry,
and the lab finds it by name (`lab.server.policies` reading the folder it wrote)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from experiments.nav import ship
from lab.server import ExperimentConfig, load_checkpoint, resolve_policy, shipped_policies
from lab.server import policies as engine_policies
from lab.server.policies import CATALOGUE
from tests.server.conftest import TINY

PACKAGE = Path(__file__).resolve().parents[2] / "lab" / "policies"


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the package's policies folder that ship.py writes and the lab reads."""
    out = tmp_path / "policies"
    shutil.copytree(PACKAGE, out)
    monkeypatch.setattr(ship, "POLICIES", out)
    monkeypatch.setattr(ship, "HELDOUT_EPISODES", 4)  # the real entries use 200
    monkeypatch.setattr(engine_policies, "shipped_dir", lambda: out)
    return out


def test_shipping_a_run_checkpoint_adds_a_policy_the_lab_finds_by_name(folder, tmp_path) -> None:
    from lab.server import train_config

    data = {**TINY, "train": {**TINY["train"], "total_steps": 200, "eval_episodes": 0}}
    run = train_config(ExperimentConfig.from_dict(data), runs_dir=tmp_path / "runs").run
    source = run.latest_checkpoint()
    entry = ship.ship(source, "tiny", row="cluttered")
    ship.write_catalogue([entry], None)

    shipped = folder / "tiny.pt"
    assert resolve_policy("tiny") == shipped
    state = load_checkpoint(shipped)
    assert "torch_rng" not in state and "buffer" not in state["agent"]
    assert entry["sha256"] == hashlib.sha256(shipped.read_bytes()).hexdigest()
    assert entry["source"] == f"run {run.id}" and entry["steps"] == state["step"]
    assert entry["world"] == "cluttered" and entry["observation"]["size"] == 41
    assert entry["heldout"]["episodes"] == 4 and entry["heldout"]["eval_set"] == "cluttered"
    catalogue = json.loads((folder / CATALOGUE).read_text())
    assert catalogue["default"] == "generalist"  # kept
    assert [p["name"] for p in catalogue["policies"]] == sorted(
        p["name"] for p in catalogue["policies"]
    )
    assert "tiny" in [p.name for p in shipped_policies()]


def test_ship_refuses_a_path_like_name_and_an_unknown_default(folder) -> None:
    with pytest.raises(ValueError, match=r"name: must be lower-case .* got 'v1.pt'"):
        ship.ship(PACKAGE / "empty.pt", "v1.pt")
    with pytest.raises(ValueError, match=r"--default: 'nope' is not shipped"):
        ship.write_catalogue([], "nope")
    assert not (folder / "v1.pt.pt").exists()


def test_a_domain_randomised_policy_ships_with_its_env_nominal() -> None:
    trained = {
        "lidar": {"noise_std": 0.04, "beams": 24},
        "robot": {"speed_error": 0.08},
        "env": {"randomize_perturbations": True, "max_episode_steps": 800},
    }
    shipped = ship.nominal_env(trained)
    assert shipped["lidar"] == {"noise_std": 0.0, "beams": 24}
    assert shipped["robot"] == {"speed_error": 0.0}
    assert shipped["env"] == {"randomize_perturbations": False, "max_episode_steps": 800}
    assert trained["lidar"]["noise_std"] == 0.04  # the run's own config is untouched
