"""Robot kinematics against the closed form, and the action mapping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lab.sim import ROBOTS, NavEnv, RobotSpec
from lab.sim.kernels import wrap
from lab.sim.oracle import unicycle

EMPTY_BIG = {"arena": {"width": 20.0, "height": 20.0}, "obstacles": []}  # the largest allowed


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    x=st.floats(-5, 5),
    y=st.floats(-5, 5),
    yaw=st.floats(-3.1, 3.1),
    v=st.floats(-0.3, 0.3),
    w=st.floats(-3, 3).filter(lambda w: abs(w) > 1e-3),
    dt=st.floats(0.01, 2.0),
)
def test_unicycle_is_the_exact_arc(x, y, yaw, v, w, dt) -> None:
    nx, ny, nyaw = unicycle(x, y, yaw, v, w, dt)
    assert nx == pytest.approx(x + v / w * (math.sin(yaw + w * dt) - math.sin(yaw)), abs=1e-9)
    assert ny == pytest.approx(y - v / w * (math.cos(yaw + w * dt) - math.cos(yaw)), abs=1e-9)
    assert math.cos(nyaw) == pytest.approx(math.cos(yaw + w * dt), abs=1e-12)
    assert math.sin(nyaw) == pytest.approx(math.sin(yaw + w * dt), abs=1e-12)
    assert -math.pi <= nyaw < math.pi


def test_straight_and_near_straight_lines() -> None:
    assert unicycle(1.0, 2.0, 0.5, 0.2, 0.0, 3.0) == pytest.approx(
        (1.0 + 0.6 * math.cos(0.5), 2.0 + 0.6 * math.sin(0.5), 0.5), abs=1e-15
    )
    a, b = unicycle(0, 0, 0, 0.2, 1e-10, 1.0), unicycle(0, 0, 0, 0.2, 1e-6, 1.0)
    assert a[0] == pytest.approx(b[0], abs=1e-12) and a[1] == pytest.approx(b[1], abs=1e-6)


@pytest.mark.parametrize("robot", ["burger", "waffle_pi"])
@pytest.mark.parametrize("action", [(1.0, 0.0), (0.3, 0.7), (-0.5, -1.0), (2.0, 5.0)])
def test_env_follows_the_closed_form_over_many_steps(robot: str, action: tuple) -> None:
    env = NavEnv(EMPTY_BIG, robot=robot, max_episode_steps=None)
    env.reset(
        seed=0, options={"start": {"x": 0.0, "y": 0.0, "yaw": 0.3}, "goal": {"x": 8.0, "y": 8.0}}
    )
    spec = ROBOTS[robot]
    v, w = spec.velocities(np.array(action, dtype=np.float32))  # what the env receives
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.array(action, dtype=np.float32))
        assert not terminated
    ex, ey, eyaw = unicycle(0.0, 0.0, 0.3, float(v), float(w), 4.0)  # 40 steps of 0.1 s
    x, y, yaw = info["pose"]
    assert (x, y) == pytest.approx((ex, ey), abs=1e-9)
    assert wrap(yaw - eyaw) == pytest.approx(0.0, abs=1e-9)
    assert info["path_length"] == pytest.approx(abs(float(v)) * 4.0, abs=1e-9)


def test_action_mapping_and_reverse() -> None:
    burger = ROBOTS["burger"]
    v, w = burger.velocities(np.array([[-1, -1], [1, 1], [0, 0], [3, -3]]))
    np.testing.assert_allclose(v, [0.0, 0.22, 0.11, 0.22])
    np.testing.assert_allclose(w, [-2.84, 2.84, 0.0, -2.84])
    v, _ = burger.with_reverse().velocities(np.array([[-1, 0], [0, 0], [1, 0]]))
    np.testing.assert_allclose(v, [-0.22, 0.0, 0.22])
    env = NavEnv(EMPTY_BIG, allow_reverse=True, max_episode_steps=None)
    env.reset(
        seed=0, options={"start": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": {"x": 5.0, "y": 5.0}}
    )
    _, _, _, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert info["pose"][0] == pytest.approx(-0.022, abs=1e-12)
    assert ROBOTS["waffle_pi"] == RobotSpec(0.26, 1.82, 0.19)
    with pytest.raises(ValueError, match=r"robot.v_min"):
        RobotSpec(0.2, 1.0, 0.1, v_min=0.5)
