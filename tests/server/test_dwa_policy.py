"""The shipped DWA planner is a policy like a checkpoint: resolved by name, evaluated,
rendered, played; deterministic under a seed; and it reaches the goal in `empty`.

Its file, lab/policies/dwa.toml, is a planner file (lab.server.planners): what needs network
weights refuses it in one line, and a malformed planner file names the key at fault.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.cli import main
from lab.server import (
    ExperimentConfig,
    checkpoint_config,
    checkpoint_observation,
    create_run,
    eval_set,
    evaluate,
    export_onnx,
    load_checkpoint,
    load_policy,
    resolve_policy,
    shipped_policy,
)
from lab.server.planners import PlannerFile, planner_text, read_planner
from lab.sim.dwa import DWAParams, DWAPlanner
from tests.server.conftest import TINY

SEED = 31_337  # neither the training eval set (10 000), the tuning (4242) nor the table (20 260)


def test_dwa_is_shipped_and_resolves_to_its_planner_file() -> None:
    path = resolve_policy("DWA")
    assert path == shipped_policy("DWA").path and path.name == "dwa.toml"
    policy = load_policy(path)
    assert isinstance(policy, DWAPlanner)
    assert policy.params == read_planner(path).params
    assert isinstance(load_policy(path, deterministic=False, device="cpu"), DWAPlanner)
    assert isinstance(load_policy(path, deterministic=False, seed=3), DWAPlanner)  # the fan
    cfg = checkpoint_config(path)
    assert (cfg.robot.preset, cfg.lidar.beams, cfg.env.obs_version) == ("burger", 36, 2)
    assert checkpoint_observation(path) == cfg.observation_spec()


def test_dwa_reaches_the_goal_in_empty() -> None:
    chosen = eval_set("empty")
    path = resolve_policy("DWA")
    cfg = chosen.configure(checkpoint_config(path))
    res = evaluate(load_policy(path), chosen.worlds(), episodes=20, seed=SEED, config=cfg)
    assert res.success_rate >= 0.95 and res.collision_rate == 0.0, res.to_dict()


def test_dwa_evaluation_is_deterministic_under_a_seed() -> None:
    """Same seed: the same episodes, step for step, whatever the pool size; another seed:
    other episodes."""
    path = resolve_policy("DWA")
    cfg = checkpoint_config(path).with_overrides({"env.max_episode_steps": 120})

    def run(seed: int, num_envs: int) -> list:
        res = evaluate(load_policy(path), "cluttered", episodes=6, seed=seed, config=cfg,
                       num_envs=num_envs)  # fmt: skip
        return [(r.seed, r.outcome, r.length, r.path_length, r.ret) for r in res.records]

    first = run(SEED, 6)
    assert run(SEED, 6) == first
    assert run(SEED, 2) == first
    assert run(SEED + 1, 6) != first


def test_lab_eval_and_lab_render_drive_dwa(tmp_path: Path, capsys) -> None:
    assert (
        main(["eval", "--policy", "DWA", "--eval-set", "empty", "--episodes", "2", "--json"]) == 0
    )
    assert '"success_rate": 1.0' in capsys.readouterr().out
    gif = tmp_path / "dwa.gif"
    assert main(["render", "DWA", "-o", str(gif), "--eval-set", "empty", "--every", "10"]) == 0
    assert gif.stat().st_size > 1000 and "goal after" in capsys.readouterr().out
    both = ["render", "DWA", "-o", str(gif), "--eval-set", "empty", "--world", "empty"]
    assert main(both) == 2
    assert "--eval-set: give either a world or an eval set" in capsys.readouterr().err


def test_what_needs_weights_refuses_the_planner_in_one_line(tmp_path: Path) -> None:
    path = resolve_policy("DWA")
    with pytest.raises(ValueError, match=r"dwa.toml: the DWA planner, not a trained network"):
        load_checkpoint(path)
    cfg = ExperimentConfig.from_dict({**TINY, "train": {**TINY["train"], "init_from": "DWA"}})
    with pytest.raises(ValueError, match=r"^train.init_from: .*dwa.toml: the DWA planner, not"):
        create_run(cfg, runs_dir=tmp_path / "runs")
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
    pytest.importorskip("onnx")
    with pytest.raises(ValueError, match=r"no weights to export"):
        export_onnx(path, tmp_path / "dwa.onnx")


def test_a_planner_file_round_trips(tmp_path: Path) -> None:
    source = read_planner(resolve_policy("DWA"))
    changed = PlannerFile("dwa", DWAParams(w_speed=0.7), source.config, "a test")
    path = tmp_path / "mine.toml"
    path.write_text(planner_text(changed, "my planner"))
    again = read_planner(path)
    assert again == changed and path.read_text().startswith("# my planner\n[planner]")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[world]\npreset = 'empty'\n", r"not a planner file \(no \[planner\] table"),
        ("[planner]\nname = 'teb'\n", r"planner.name: must be one of \['dwa'\], got 'teb'"),
        ("[planner]\nname = 'dwa'\nspeed = 1\n", r"planner.speed: unknown key"),
        (
            "[planner]\nname = 'dwa'\n[planner.params]\nhorizon_s = 9.0\n",
            r"planner.params.horizon_s: must be a number in \[0.2, 5\], got 9.0",
        ),
        (
            "[planner]\nname = 'dwa'\n[planner.params]\nw_gain = 1.0\n",
            r"planner.params.w_gain: unknown DWA parameter",
        ),
        ("[planner]\nname = 'dwa'\n[algo]\nname = 'sac'\n", r"algo: not a planner file's table"),
        ("[planner]\nname = 'dwa'\n[lidar]\nbeams = 0\n", r"lidar.beams: must be greater"),
        ("[planner\n", r"not a readable planner file"),
    ],
)
def test_a_bad_planner_file_names_the_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_policy(path)
    assert main(["eval", "--policy", str(path), "--episodes", "1"]) == 2
