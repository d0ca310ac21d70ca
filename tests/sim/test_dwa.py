"""lab.sim.dwa: the Dynamic Window Approach reads the policies' observation and drives safely.

The planner is stateless and batched: its command depends on one observation alone, whatever
batch it comes in; it stays inside the dynamic window and the robot's limits; it turns away
from a wall it would hit; and bad parameters are one-line errors naming the parameter.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import ROBOTS, Box, Circle, NavEnv, World
from lab.sim.dwa import DWAParams, DWAPlanner
from lab.sim.shapes import Arena, Point, Pose


def _planner(env: NavEnv, **params) -> DWAPlanner:
    return DWAPlanner(env.unwrapped.sim.robot, env.observation_spec, 0.1, DWAParams(**params))


def _observations(n: int = 12) -> tuple[NavEnv, np.ndarray]:
    env = NavEnv("cluttered", shortest_path=False)
    obs = []
    for seed in range(n):
        o, _ = env.reset(seed=seed)
        for _ in range(seed % 4):  # some with a non-zero previous action
            o, *_ = env.step(np.array([0.3 * (seed % 3) - 0.3, 0.5 - 0.1 * seed]))
        obs.append(o)
    return env, np.stack(obs)


def test_a_command_depends_on_its_observation_alone() -> None:
    env, obs = _observations()
    planner = _planner(env)
    batch = planner.act(obs)
    assert batch.shape == (len(obs), 2) and batch.dtype == np.float32
    one_by_one = np.stack([planner.act(o) for o in obs])
    np.testing.assert_array_equal(batch, one_by_one)
    shuffled = np.random.default_rng(0).permutation(len(obs))
    np.testing.assert_array_equal(planner.act(obs[shuffled]), batch[shuffled])
    assert np.all(np.abs(batch) <= 1.0)


def test_commands_stay_in_the_dynamic_window() -> None:
    env, obs = _observations()
    planner = _planner(env, acc_v=0.5, acc_w=1.0)
    robot = ROBOTS["burger"]
    v0, w0 = robot.velocities(obs[:, -2:])
    v, w = planner.commands(obs)
    assert np.all(np.abs(v - v0) <= 0.5 * 0.1 + 1e-9) and np.all(np.abs(w - w0) <= 0.1 + 1e-9)
    assert np.all((v >= robot.v_min) & (v <= robot.v_max)) and np.all(np.abs(w) <= robot.w_max)


def _drive(world: World, steps: int) -> tuple[str | None, float]:
    """Drive DWA in ``world`` for up to ``steps``: the outcome and the smallest LiDAR range."""
    env = NavEnv(world, shortest_path=False, max_episode_steps=steps)
    planner = _planner(env)
    obs, info = env.reset(seed=0)
    nearest = math.inf
    while True:
        obs, _, terminated, truncated, info = env.step(planner.act(obs))
        nearest = min(nearest, float(info["ranges"].min()))
        if terminated or truncated:
            return info["outcome"], nearest


def test_it_goes_around_an_obstacle_on_the_straight_line_to_the_goal() -> None:
    post = Circle(0.0, 0.05, 0.25)
    world = World(Arena(3.7, 3.85), [post], start=Pose(-1.2, 0.0, 0.0), goal=Point(1.2, 0.0))
    outcome, nearest = _drive(world, 300)
    assert outcome == "goal" and nearest > 0.105 + 0.02  # the footprint plus most of the margin


def test_it_never_touches_a_wall_between_it_and_the_goal() -> None:
    """Straight behind a long wall the goal is a local minimum DWA may not leave (it is a
    local planner), but it must not drive into the wall."""
    wall = Box(0.0, 0.0, 0.1, 1.4, 0.0)
    world = World(Arena(3.7, 3.85), [wall], start=Pose(-0.8, 0.0, 0.0), goal=Point(1.0, 0.0))
    outcome, nearest = _drive(world, 200)
    assert outcome != "collision" and nearest > 0.105 + 0.02


def test_a_robot_inside_the_margin_gets_no_closer() -> None:
    """0.02 m from a wall (inside the 0.03 m margin), facing it: only commands that keep the
    gap are admissible, so it never shrinks (to a millimetre: the scan is sampled)."""
    wall = Box(0.0, 0.0, 0.1, 3.0, 0.0)
    start = Pose(-0.05 - 0.105 - 0.02, 0.0, 0.0)
    world = World(Arena(3.7, 3.85), [wall], start=start, goal=Point(-1.5, 1.5))
    env = NavEnv(world, shortest_path=False)
    planner = _planner(env)
    obs, info = env.reset(seed=0)
    gap = float(info["ranges"].min())
    for _ in range(30):
        obs, _, terminated, _, info = env.step(planner.act(obs))
        assert info["outcome"] != "collision" and float(info["ranges"].min()) > gap - 1e-3
        if terminated:
            break


def test_without_the_previous_action_the_window_is_every_velocity() -> None:
    env = NavEnv("empty", previous_action=False, shortest_path=False)
    obs, _ = env.reset(seed=3)
    planner = DWAPlanner(ROBOTS["burger"], env.observation_spec, 0.1)
    action = planner.act(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


def test_the_observation_size_is_checked() -> None:
    env = NavEnv("empty", shortest_path=False)
    with pytest.raises(ValueError, match=r"obs: expected 41 entries per observation, got 40"):
        _planner(env).act(np.zeros(40, dtype=np.float32))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"w_heading": -1.0}, r"w_heading: must be a number in \[0, 100\], got -1.0"),
        ({"horizon_s": math.nan}, r"horizon_s: must be a number in \[0.2, 5\], got nan"),
        ({"v_samples": 1}, r"v_samples: must be an integer in \[2, 50\], got 1"),
        ({"w_samples": 5.0}, r"w_samples: must be an integer in \[3, 101\], got 5.0"),
        ({"margin": True}, r"margin: must be a number in \[0, 0.3\], got True"),
    ],
)
def test_bad_parameters_are_one_line_errors_naming_them(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DWAParams(**changes)
    with pytest.raises(ValueError, match="planner.params." + message):
        DWAParams.from_dict(changes, prefix="planner.params.")


def test_unknown_parameters_are_named() -> None:
    with pytest.raises(ValueError, match=r"^speed: unknown DWA parameter \(allowed: horizon_s, "):
        DWAParams.from_dict({"speed": 1.0})
    assert DWAParams.from_dict(DWAParams(w_speed=0.7).to_dict()) == DWAParams(w_speed=0.7)
