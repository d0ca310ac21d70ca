"""A LaserScan of any layout, resampled to a policy's beams, against the simulator's LiDAR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import ROBOTS, NavEnv
from lab.sim.scan import ScanLayout, ScanResampler, goal_in_robot_frame, resample_scan

SCANS = {
    # an LDS-01 (TurtleBot3): 360 beams from 0 rad, 1° apart, 0.12-3.5 m
    "lds01": ScanLayout(360, 0.0, math.radians(1.0), 0.12, 3.5),
    # a 720-beam scanner whose beam 0 points backwards (from -π), 0.05-12 m
    "from_minus_pi": ScanLayout(720, -math.pi, math.pi / 360, 0.05, 12.0),
    # an LDS-01 mounted backwards: its frame is the robot's turned by π
    "mounted_backwards": ScanLayout(360, 0.0, math.radians(1.0), 0.12, 3.5, math.pi),
    # clockwise: negative increment
    "clockwise": ScanLayout(360, 0.0, -math.radians(1.0), 0.12, 3.5),
}


def _as_scan(sim_ranges: np.ndarray, layout: ScanLayout) -> np.ndarray:
    """The sim's full-circle scan (beam k at 2πk/n) as the scanner of ``layout`` reports it:
    in its beam order, no return as +inf, too close as -inf (REP 117)."""
    n = sim_ranges.shape[0]
    k = np.rint(np.mod(layout.angles(), 2 * math.pi) / (2 * math.pi / n)).astype(int) % n
    scan = sim_ranges[k].astype(np.float64)
    scan[scan >= min(layout.range_max, 50.0)] = np.inf
    scan[scan < layout.range_min] = -np.inf
    return scan


@pytest.mark.parametrize("name", sorted(SCANS))
def test_resampled_scans_match_the_simulated_lidar(name: str) -> None:
    layout = SCANS[name]
    policy_env = NavEnv("cluttered")  # the default policy's LiDAR: 36 beams, 0.12-3.5 m
    scan_env = NavEnv("cluttered", lidar_beams=layout.count, lidar_range=(0.0, 50.0))
    resampler = ScanResampler(policy_env.observation_spec, layout)
    assert resampler.uncovered == []
    obs, info = policy_env.reset(seed=9)
    _, scan_info = scan_env.reset(seed=9)
    rng = np.random.default_rng(1)
    for _ in range(60):
        scan = _as_scan(scan_info["ranges"], layout)
        np.testing.assert_allclose(resampler.ranges(scan), info["ranges"], atol=1e-5)
        goal = goal_in_robot_frame(info["pose"], policy_env.goal)
        features = resampler.observation(scan, goal, tuple(obs[-2:]))
        np.testing.assert_allclose(features, obs, atol=1e-5)
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, _, terminated, truncated, info = policy_env.step(action)
        _, _, _, _, scan_info = scan_env.step(action)
        assert scan_info["pose"] == info["pose"]
        if terminated or truncated:
            obs, info = policy_env.reset(seed=10)
            _, scan_info = scan_env.reset(seed=10)


def test_readings_without_a_return_and_uncovered_beams() -> None:
    spec = NavEnv("empty", lidar_beams=8).observation_spec  # every 45°, 0.12-3.5 m
    # a 270° scanner from -135°, 1° apart, 0.2-8 m: the beam straight back (180°) is unseen
    layout = ScanLayout(271, math.radians(-135), math.radians(1), 0.2, 8.0)
    resampler = ScanResampler(spec, layout)
    assert resampler.uncovered == [4]
    scan = np.full(271, 2.0)
    scan[135] = np.nan  # 0° ahead: invalid -> no return
    scan[180] = 0.0  # 45°: an LDS-style 0 -> no return
    scan[225] = 0.1  # 90°: below the scanner's range_min -> no return
    scan[0] = -np.inf  # -135°: too close -> range_min
    scan[45] = 9.0  # -90°: beyond the scanner's range_max -> no return
    scan[90] = 0.05 + 0.2  # -45°: valid
    expected = [3.5, 3.5, 3.5, 2.0, 3.5, 0.12, 3.5, 0.25]
    np.testing.assert_allclose(resample_scan(spec, layout, scan), expected)
    with pytest.raises(ValueError, match="scan ranges: expected 271 readings, got 10"):
        resampler.ranges(np.zeros(10))
    with pytest.raises(ValueError, match=r"scan\.angle_increment: must be finite and non-zero"):
        ScanLayout(10, 0.0, 0.0, 0.1, 1.0)


def test_commands_and_actions_are_inverse() -> None:
    robot = ROBOTS["burger"]
    a = np.array([[-1.0, 1.0], [0.3, -0.25], [1.0, 0.0]])
    v, w = robot.velocities(a)
    np.testing.assert_allclose(robot.actions(v, w), a, atol=1e-12)
    np.testing.assert_allclose(robot.actions(1.0, -10.0), [1.0, -1.0])  # clipped
