"""ONNX export: both graphs agree with the torch policy over env observations (onnxruntime),
and the file carries the whole deployment contract in metadata_props."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from lab.cli import main
from lab.server import (
    ExperimentConfig,
    checkpoint_config,
    checkpoint_observation,
    export_onnx,
    load_policy,
    train_config,
)
from lab.sim.scan import goal_in_robot_frame

POLICIES = Path(__file__).resolve().parents[2] / "lab" / "policies"
TOL = 1e-5


def _tiny(tmp_path_factory, reverse: bool = False, **env) -> Path:
    cfg = ExperimentConfig.from_dict(
        {
            "robot": {"allow_reverse": reverse},
            "env": {"max_episode_steps": 40, **env},
            "algo": {"name": "sac", "hidden": [16], "learning_starts": 50, "batch_size": 16},
            "train": {
                "total_steps": 100,
                "num_envs": 2,
                "checkpoint_every": 100,
                "eval_every": 100,
                "eval_episodes": 1,
                "log_every": 50,
            },
        }
    )
    return train_config(cfg, runs_dir=tmp_path_factory.mktemp("runs")).run.latest_checkpoint()


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[str, Path]:
    return {
        "default (v1 SAC)": POLICIES / "cluttered.pt",
        "escape (v1 PPO, normalised)": POLICIES / "escape.pt",
        "v2 without previous action": _tiny(tmp_path_factory, previous_action=False),
        "v2 reverse, goal_range 3": _tiny(tmp_path_factory, goal_range=3.0, reverse=True),
        "v2 with previous scan": _tiny(tmp_path_factory, previous_scan=True),
    }


def _rollout(path: Path, steps: int = 120):
    """(obs, raw inputs) along the torch policy's own episodes in its training world."""
    cfg, policy = checkpoint_config(path), load_policy(path)
    env = cfg.make_eval_env()
    robot = env.robot
    obs_rows, ranges, goals, prev, prev_ranges = [], [], [], [], []
    obs, info = env.reset(seed=0)
    last, before = np.zeros(2), info["ranges"]
    for t in range(steps):
        obs_rows.append(obs)
        ranges.append(info["ranges"])
        prev_ranges.append(before)
        before = info["ranges"]
        goals.append(goal_in_robot_frame(info["pose"], env.goal))
        v, w = robot.velocities(last)
        prev.append((float(v), float(w)))
        action = policy.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        last = np.clip(action, -1, 1)
        if terminated or truncated:
            obs, info = env.reset(seed=t + 1)
            last, before = np.zeros(2), info["ranges"]
    f32 = np.float32
    return (np.array(obs_rows, f32), np.array(ranges, f32), np.array(goals, f32),
            np.array(prev, f32), np.array(prev_ranges, f32), robot)  # fmt: skip


def _props(path: Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


@pytest.mark.parametrize(
    "name",
    ["default (v1 SAC)", "escape (v1 PPO, normalised)", "v2 without previous action",
     "v2 reverse, goal_range 3", "v2 with previous scan"],
)  # fmt: skip
def test_both_graphs_match_torch_over_env_observations(checkpoints, tmp_path, name) -> None:
    path = checkpoints[name]
    policy = load_policy(path)
    spec = checkpoint_observation(path)
    obs, ranges, goals, prev, prev_ranges, robot = _rollout(path)
    with torch.no_grad():
        actions = policy(torch.from_numpy(obs)).clamp(-1, 1).numpy().astype(np.float64)
    v, w = robot.velocities(actions)
    expected_cmd = np.stack([v, w], axis=1)

    plain = export_onnx(path, tmp_path / "policy.onnx")
    session = ort.InferenceSession(str(plain), providers=["CPUExecutionProvider"])
    (onnx_actions,) = session.run(["action"], {"obs": obs})
    np.testing.assert_allclose(onnx_actions, actions, atol=TOL, rtol=0)

    raw = export_onnx(path, tmp_path / "raw.onnx", raw_io=True)
    session = ort.InferenceSession(str(raw), providers=["CPUExecutionProvider"])
    feeds = {"ranges": ranges, "goal": goals}
    if spec.previous_action:
        feeds["prev_cmd"] = prev
    if spec.previous_scan:
        feeds["prev_ranges"] = prev_ranges
    assert sorted(i.name for i in session.get_inputs()) == sorted(feeds)
    (cmd,) = session.run(["cmd"], feeds)
    np.testing.assert_allclose(cmd, expected_cmd, atol=TOL, rtol=0)
    # no return reads range_max, as the sim's LiDAR reports it
    far = ranges.copy()
    far[:, 0] = np.inf
    (inf_cmd,) = session.run(["cmd"], {**feeds, "ranges": far})
    far[:, 0] = spec.range_max
    (max_cmd,) = session.run(["cmd"], {**feeds, "ranges": far})
    np.testing.assert_array_equal(inf_cmd, max_cmd)


def test_the_contract_is_in_the_metadata(checkpoints, tmp_path) -> None:
    path = checkpoints["escape (v1 PPO, normalised)"]
    cfg, spec, policy = checkpoint_config(path), checkpoint_observation(path), load_policy(path)
    raw = _props(export_onnx(path, tmp_path / "raw.onnx", raw_io=True))
    plain = _props(export_onnx(path, tmp_path / "plain.onnx"))
    assert raw["mapless.graph"] == "raw_io" and plain["mapless.graph"] == "observation"
    assert set(json.loads(raw["mapless.inputs"])) == {"ranges", "goal", "prev_cmd"}
    assert set(json.loads(plain["mapless.inputs"])) == {"obs"}
    for props in (raw, plain):
        assert props["mapless.obs_spec_version"] == "1"
        assert json.loads(props["mapless.observation_spec"]) == spec.to_dict()
        assert (
            int(props["mapless.beams"])
            == spec.beams
            == len(json.loads(props["mapless.beam_angles_rad"]))
        )
        assert float(props["mapless.range_max_m"]) == cfg.lidar.range_max
        assert float(props["mapless.range_min_m"]) == cfg.lidar.range_min
        assert float(props["mapless.arena_diagonal_m"]) == pytest.approx(math.hypot(3.7, 3.85))
        assert "arena's diagonal" in props["mapless.goal_encoding"]
        assert props["mapless.previous_action"] == "true"
        norm = json.loads(props["mapless.obs_normalization"])
        np.testing.assert_allclose(norm["mean"], policy.metadata["obs_norm"]["mean"])
        assert norm["clip"] == policy.metadata["obs_norm"]["clip"]
        assert (
            float(props["mapless.v_max_mps"]) == 0.22
            and float(props["mapless.w_max_radps"]) == 2.84
        )
        assert float(props["mapless.v_min_mps"]) == 0.0
        assert float(props["mapless.dt_s"]) == cfg.env.dt
        assert props["mapless.robot"] == "burger"
        assert props["mapless.training_world"] == cfg.make_world().name
        assert len(json.loads(props["mapless.obs_layout"])) == spec.size
    v2 = _props(export_onnx(checkpoints["v2 reverse, goal_range 3"], tmp_path / "v2.onnx"))
    assert v2["mapless.obs_spec_version"] == "2" and float(v2["mapless.goal_range_m"]) == 3.0
    assert (
        _props(export_onnx(POLICIES / "cluttered.pt", tmp_path / "d.onnx"))[
            "mapless.obs_normalization"
        ]
        == "none"
    )


def test_lab_export_raw_io(checkpoints, tmp_path, capsys) -> None:
    out = tmp_path / "raw.onnx"
    assert main(["export", str(POLICIES / "cluttered.pt"), "-o", str(out), "--raw-io"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert _props(out)["mapless.graph"] == "raw_io"


def test_raw_io_refuses_a_gymnasium_policy(tmp_path) -> None:
    cfg = ExperimentConfig.from_dict(
        {
            "env": {"id": "Pendulum-v1"},
            "algo": {"name": "sac", "hidden": [8], "learning_starts": 20, "batch_size": 8},
            "train": {
                "total_steps": 40,
                "checkpoint_every": 40,
                "eval_every": 40,
                "eval_episodes": 1,
                "log_every": 20,
            },
        }
    )
    ckpt = train_config(cfg, runs_dir=tmp_path).run.latest_checkpoint()
    with pytest.raises(ValueError, match=r"raw_io: .* Gymnasium env 'Pendulum-v1'"):
        export_onnx(ckpt, tmp_path / "x.onnx", raw_io=True)
    props = _props(export_onnx(ckpt, tmp_path / "p.onnx"))
    assert props["mapless.env_id"] == "Pendulum-v1" and props["mapless.graph"] == "observation"
