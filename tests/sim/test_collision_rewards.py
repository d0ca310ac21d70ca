"""Collision is exact geometry; each reward preset pays what its formula says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import REWARD_PRESETS, REWARD_TERMS, NavEnv, RewardSpec, WorldError

FORWARD = np.array([1.0, 0.0], dtype=np.float32)  # v = 0.22 m/s, ω = 0 for the burger


def arena(*obstacles: dict, width: float = 4.0, height: float = 4.0) -> dict:
    return {"arena": {"width": width, "height": height}, "obstacles": list(obstacles)}


def drive(env: NavEnv, start: tuple, goal: tuple, steps: int, action=FORWARD) -> list:
    env.reset(
        seed=0,
        options={
            "start": dict(zip(["x", "y", "yaw"], start, strict=True)),
            "goal": {"x": goal[0], "y": goal[1]},
        },
    )
    out = []
    for _ in range(steps):
        out.append(env.step(action))
        if out[-1][2] or out[-1][3]:
            break
    return out


@pytest.mark.parametrize(
    ("obstacle", "contact_x"),
    [
        ({"kind": "circle", "x": 1.0, "y": 0.0, "radius": 0.2}, 1.0 - 0.2 - 0.105),
        ({"kind": "box", "x": 1.0, "y": 0.0, "width": 0.4, "height": 0.6, "yaw": 0.0}, 0.8 - 0.105),
        (
            {"kind": "polygon", "points": [[0.9, -0.5], [1.4, -0.5], [1.4, 0.5], [0.9, 0.5]]},
            0.9 - 0.105,
        ),
        ({"kind": "segment", "x1": 0.9, "y1": -1.0, "x2": 0.9, "y2": 1.0}, 0.9 - 0.105),
    ],
)
def test_collision_on_the_first_step_the_footprint_touches(
    obstacle: dict, contact_x: float
) -> None:
    env = NavEnv(arena(obstacle), max_episode_steps=None)
    steps = drive(env, (-0.2, 0.0, 0.0), (-1.5, 1.5), 100)
    expected = math.ceil((contact_x + 0.2) / 0.022 - 1e-9)  # first step with x >= contact
    assert len(steps) == expected
    _, _, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and info["outcome"] == "collision"
    assert info["pose"][0] >= contact_x - 1e-12
    assert all(s[4]["outcome"] is None for s in steps[:-1])


def test_touching_a_wall_is_a_collision_and_near_is_not() -> None:
    env = NavEnv(arena(), max_episode_steps=None)
    still = np.array([-1.0, 0.0], dtype=np.float32)
    assert drive(env, (2.0 - 0.105 - 1e-9, 0.0, 0.0), (0.0, 0.0), 1, still)[0][4]["outcome"] is None
    with pytest.raises(WorldError, match=r"start: .* in collision"):
        drive(env, (2.0 - 0.105, 0.0, 0.0), (0.0, 0.0), 1, still)


def test_no_tunnelling_through_a_thin_wall_at_a_long_control_period() -> None:
    wall = {"kind": "box", "x": 1.0, "y": 0.0, "width": 0.032, "height": 2.0}
    env = NavEnv(arena(wall), dt=2.0, max_episode_steps=None)  # 0.44 m per step
    steps = drive(env, (0.3, 0.0, 0.0), (-1.5, 1.5), 5)
    assert len(steps) == 2 and steps[-1][4]["outcome"] == "collision"
    assert steps[-1][4]["pose"][0] < 1.0 - 0.016  # stopped at the wall, not behind it


def one_step(reward, start=(-1.0, 0.0, 0.0), goal=(1.0, 0.0), action=FORWARD):
    env = NavEnv(arena(), reward=reward, max_episode_steps=None)
    return drive(env, start, goal, 1, action)[0]


def test_presets_on_a_free_straight_step() -> None:
    progress = 0.022  # straight towards the goal at 0.22 m/s for 0.1 s
    expected = {
        "thesis": 30 * progress,
        "sparse": 0.0,
        "cimurs": 0.5 * 1.0,
        "progress_time": 30 * progress - 0.1,
        "default": 30 * progress - 0.05,
    }
    for name, value in expected.items():
        _, reward, terminated, _, info = one_step(name)
        assert not terminated
        assert reward == pytest.approx(value, abs=1e-9), name
        assert info["reward_terms"]["progress"] == pytest.approx(progress, abs=1e-12)


def test_proximity_and_turning_terms() -> None:
    # 0.4 m from the wall ahead after the step: proximity 1 - 0.4 = 0.6; turning at half rate
    start = (2.0 - 0.4 - 0.022, 0.0, 0.0)
    _, reward, _, _, info = one_step(
        "cimurs", start=start, goal=(0.0, 1.5), action=np.array([1.0, 0.0], dtype=np.float32)
    )
    assert info["reward_terms"]["proximity"] == pytest.approx(0.6, abs=1e-9)
    assert reward == pytest.approx(0.5 - 0.5 * 0.6, abs=1e-9)
    _, reward, _, _, info = one_step("cimurs", action=np.array([-1.0, 0.5], dtype=np.float32))
    assert info["reward_terms"]["angular"] == pytest.approx(0.5)
    assert reward == pytest.approx(-0.25, abs=1e-9)


def test_terminal_steps_pay_the_terminal_term_only() -> None:
    for name in ("thesis", "progress_time", "default", "cimurs", "sparse", "geodesic"):
        _, reward, terminated, _, info = one_step(name, start=(0.69, 0.0, 0.0), goal=(1.0, 0.0))
        assert terminated and info["outcome"] == "goal" and reward == 100.0
        _, reward, terminated, _, info = one_step(name, start=(2 - 0.105 - 0.01, 0.0, 0.0))
        assert terminated and info["outcome"] == "collision" and reward == -100.0


def test_custom_weights_and_errors() -> None:
    _, reward, _, _, _ = one_step({"progress": 10.0, "time": -1.0, "forward": 2.0})
    assert reward == pytest.approx(0.22 - 1.0 + 2.0, abs=1e-9)
    assert set(REWARD_PRESETS) == {
        "thesis",
        "sparse",
        "cimurs",
        "progress_time",
        "default",
        "geodesic",
    }
    assert all(set(w) <= set(REWARD_TERMS) for w in REWARD_PRESETS.values())
    with pytest.raises(ValueError, match=r"reward.speed: unknown term"):
        RewardSpec.from_config({"speed": 1.0})
    with pytest.raises(ValueError, match=r"reward: unknown preset 'dense'"):
        RewardSpec.from_config("dense")
    with pytest.raises(ValueError, match=r"reward.goal: must be a finite number"):
        RewardSpec.from_config({"goal": float("nan")})


def test_previous_distance_restarts_every_episode() -> None:
    """The thesis kept d_{t-1} across episodes: a spurious penalty on every first step."""
    env = NavEnv(arena(), reward="thesis", max_episode_steps=None)
    drive(env, (-1.5, -1.5, 0.0), (1.5, 1.5), 20)
    first = drive(env, (1.0, 0.0, math.pi), (-1.0, 0.0), 1)[0]
    assert first[4]["reward_terms"]["progress"] == pytest.approx(0.022, abs=1e-12)
    assert first[1] == pytest.approx(0.66, abs=1e-9)
