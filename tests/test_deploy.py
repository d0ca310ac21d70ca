"""The ROS-free deployment core: an LDS-01-like scan from the simulator, through the raw-io
ONNX file, drives the robot exactly as the torch policy does."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lab.deploy import DeployedPolicy
from lab.server import checkpoint_config, export_onnx, load_policy
from lab.sim import NavEnv
from lab.sim.scan import ScanLayout, goal_in_robot_frame

POLICY = Path(__file__).resolve().parents[1] / "lab" / "policies" / "cluttered.pt"
LDS01 = ScanLayout(360, -math.pi, math.radians(1.0), 0.12, 3.5)  # beam 0 pointing backwards


def test_a_scan_driven_episode_matches_the_torch_policy(tmp_path) -> None:
    deployed = DeployedPolicy(export_onnx(POLICY, tmp_path / "raw.onnx", raw_io=True))
    cfg, policy = checkpoint_config(POLICY), load_policy(POLICY)
    assert deployed.dt == cfg.env.dt and deployed.goal_radius == cfg.env.goal_radius
    env = cfg.make_eval_env()
    # the same robot with a 360-beam LiDAR that sees everything: the "real" scanner
    scanner = NavEnv(
        cfg.make_world(), **{**cfg.env_kwargs(), "lidar_beams": 360, "lidar_range": (0.0, 50.0)}
    )
    robot = env.robot
    k = np.rint(np.mod(LDS01.angles(), 2 * math.pi) / (2 * math.pi / 360)).astype(int) % 360
    assert robot.actions(*deployed.start_command).tolist() == [0.0, 0.0]
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        _, scan_info = scanner.reset(seed=seed)
        cmd = None
        for _ in range(500):
            sim = scan_info["ranges"]
            scan = np.where(sim[k] >= 3.5, np.inf, sim[k])  # an LDS-01 driver's no-return
            goal = goal_in_robot_frame(info["pose"], env.goal)
            cmd = deployed.command(scan, LDS01, goal, cmd)
            v, w = robot.velocities(policy.act(obs))
            assert cmd == pytest.approx((float(v), float(w)), abs=1e-5)
            action = robot.actions(*cmd)
            obs, _, terminated, truncated, info = env.step(action)
            _, _, _, _, scan_info = scanner.step(action)
            if terminated or truncated:
                break
        assert info["outcome"] == "goal", seed


def test_only_raw_io_files_are_accepted(tmp_path) -> None:
    with pytest.raises(ValueError, match="not a raw-io policy"):
        DeployedPolicy(export_onnx(POLICY, tmp_path / "plain.onnx"))
