"""lab.server.eval_sets: the named held-out sets, their worlds, what they impose, the CLI.

The ``random`` set's layouts are exactly the committed files the navigation table measures
(experiments/nav/eval_worlds/random_heldout/), ``escape`` the table's escape world; every set
builds the same worlds every time; a set imposes its time limit and perturbations on the
policy's own settings; bad names and values are one-line errors naming the flag.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.cli import main
from lab.server import EVAL_SETS, ExperimentConfig, eval_set
from lab.server.eval_sets import perturb
from lab.server.evaluate import resolve_worlds
from lab.sim import World

REPO = Path(__file__).resolve().parents[2]
NAV = REPO / "experiments" / "nav"


def test_the_sets_the_issue_names_are_there() -> None:
    assert set(EVAL_SETS) == {
        "random", "empty", "cluttered", "escape", "moving", "rooms", "large", "lidar_noise",
        "speed_error",
    }  # fmt: skip


def test_the_random_set_is_the_committed_held_out_layouts() -> None:
    files = resolve_worlds(str(NAV / "eval_worlds" / "random_heldout"))
    assert [w.to_dict() for w in eval_set("random").worlds()] == [w.to_dict() for w in files]


def test_the_escape_set_is_the_tables_escape_world() -> None:
    (world,) = eval_set("escape").worlds()
    table_world = World.from_json(NAV / "worlds" / "escape_random.json")
    assert world.to_dict() == table_world.to_dict()


@pytest.mark.parametrize("name", ["rooms", "large"])
def test_generated_sets_are_the_same_every_time(name: str) -> None:
    first = [w.to_dict() for w in eval_set(name).worlds()]
    assert len(first) == 100 and len({str(w) for w in first}) == 100
    assert [w.to_dict() for w in eval_set(name).worlds()] == first


def test_a_set_imposes_its_settings_on_the_policys_own() -> None:
    cfg = ExperimentConfig.from_dict({"lidar": {"beams": 24}, "env": {"max_episode_steps": 50}})
    noisy = eval_set("lidar_noise").configure(cfg)
    assert (noisy.lidar.noise_std, noisy.lidar.beams, noisy.env.max_episode_steps) == (
        0.03,
        24,
        400,
    )
    slipping = eval_set("speed_error").configure(cfg)
    assert slipping.env_kwargs()["speed_error"] == 0.05 and slipping.lidar.noise_std == 0.0
    assert eval_set("large").configure(cfg).env.max_episode_steps == 1000


def test_a_set_fixes_the_perturbations_a_robust_policy_trained_with() -> None:
    robust = ExperimentConfig.from_dict(
        {
            "lidar": {"noise_std": 0.04},
            "robot": {"speed_error": 0.08},
            "env": {"randomize_perturbations": True},
        }
    )
    clean = eval_set("random").configure(robust).env_kwargs()
    assert (clean["lidar_noise_std"], clean["speed_error"]) == (0.0, 0.0)
    assert clean["randomize_perturbations"] is False
    noisy = eval_set("lidar_noise").configure(robust).env_kwargs()
    assert (noisy["lidar_noise_std"], noisy["speed_error"], noisy["randomize_perturbations"]) == (
        0.03,
        0.0,
        False,
    )
    assert perturb(robust, speed_error=0.05).env_kwargs()["randomize_perturbations"] is False


def test_perturbations_are_validated_naming_the_parameter() -> None:
    cfg = ExperimentConfig()
    assert perturb(cfg, lidar_noise=0.02, speed_error=0.1).env_kwargs()["speed_error"] == 0.1
    with pytest.raises(ValueError, match=r"^lidar_noise: must be a number in \[0, 1\] m, got 2"):
        perturb(cfg, lidar_noise=2.0)
    with pytest.raises(ValueError, match=r"^speed_error: must be a number in \[0, 0.5\], got -0"):
        perturb(cfg, speed_error=-0.1)
    with pytest.raises(ValueError, match=r"^eval_set: unknown set 'hall' \(sets: random, empty,"):
        eval_set("hall")


def test_lab_eval_takes_a_set_and_perturbations(capsys) -> None:
    args = ["eval", "--policy", "empty", "--episodes", "2", "--json"]
    assert main([*args, "--eval-set", "speed_error", "--lidar-noise", "0.01"]) == 0
    assert '"episodes": 2' in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--eval-set", "hall"], "lab eval: error: --eval-set: unknown set 'hall' (sets: random"),
        (["--eval-set", "rooms", "--world", "empty"], "--eval-set: give either worlds or an eval"),
        (["--lidar-noise", "-1"], "lab eval: error: --lidar-noise: must be a number in [0, 1] m"),
        (["--speed-error", "0.9"], "lab eval: error: --speed-error: must be a number in [0, 0.5]"),
    ],
)
def test_bad_eval_arguments_are_one_line_errors(capsys, extra: list[str], message: str) -> None:
    assert main(["eval", "--policy", "empty", "--episodes", "1", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_gymnasium_policy_has_no_held_out_sets_nor_perturbations() -> None:
    cfg = ExperimentConfig.from_dict({"env": {"id": "Pendulum-v1"}})
    with pytest.raises(ValueError, match=r"^eval_set: the policy runs Gymnasium env 'Pendulum-v1'"):
        eval_set("rooms").configure(cfg)
    with pytest.raises(ValueError, match=r"^speed_error: applies to the navigation env only"):
        perturb(cfg, speed_error=0.05)
