"""Fuzzing the world format: any JSON is either a world that then runs (an env resets on it,
plans its shortest path, builds its distance field and steps) or a WorldError — never another
exception. The generators mostly make plausible values (so that about one world in ten is
valid and runs), with NaN, infinities, extremes, wrong types and unknown keys mixed in."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lab.sim import NavEnv, World, WorldError

NUMBERS = st.one_of(
    st.floats(-3.0, 3.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -0.0, 1e-12, 1e308, -1e308, 20.0, 20.0001, 1e-300]),
    st.integers(-5, 5),
)
JUNK = st.one_of(st.none(), st.booleans(), st.text(max_size=5), st.lists(NUMBERS, max_size=3))
#: Mostly plausible numbers (inside a small arena, or just outside it), sometimes anything.
NEAR = st.floats(-2.5, 2.5)
SIZE = st.floats(-0.05, 1.0)
VALUE = st.one_of(NEAR, NEAR, NEAR, NEAR, NEAR, NUMBERS, JUNK)
LENGTH = st.one_of(SIZE, SIZE, SIZE, SIZE, SIZE, NUMBERS, JUNK)
POINT = st.one_of(st.lists(NEAR, min_size=2, max_size=2), st.lists(VALUE, max_size=3))

OBSTACLE = st.one_of(
    st.fixed_dictionaries(
        {"kind": st.just("circle"), "x": VALUE, "y": VALUE, "radius": LENGTH},
        optional={"velocity": POINT},
    ),
    st.fixed_dictionaries(
        {"kind": st.just("box"), "x": VALUE, "y": VALUE, "width": LENGTH, "height": LENGTH},
        optional={"yaw": VALUE, "velocity": POINT},
    ),
    st.fixed_dictionaries(
        {"kind": st.just("segment"), "x1": VALUE, "y1": VALUE, "x2": VALUE, "y2": VALUE},
        optional={"thickness": LENGTH, "velocity": POINT},
    ),
    st.fixed_dictionaries(
        {"kind": st.just("polygon"), "points": st.lists(POINT, max_size=12)},
        optional={"velocity": POINT},
    ),
    st.dictionaries(st.sampled_from(["kind", "x", "y", "radius", "typo"]), VALUE, max_size=4),
    JUNK,
)
ARENA = st.one_of(
    *[st.fixed_dictionaries({"width": st.floats(0.5, 6.0), "height": st.floats(0.5, 6.0)})] * 6,
    st.fixed_dictionaries({"width": VALUE, "height": VALUE}),
    JUNK,
)
WORLD = st.fixed_dictionaries(
    {"arena": ARENA},
    optional={
        "version": st.sampled_from([1, 1, 1, 1, 2, "1"]),
        "name": st.one_of(st.text(max_size=8), st.text(max_size=8), JUNK),
        "procedural": st.one_of(st.booleans(), st.booleans(), st.booleans(), JUNK),
        "obstacles": st.one_of(st.lists(OBSTACLE, max_size=8), JUNK),
        "start": st.one_of(
            st.fixed_dictionaries({"x": VALUE, "y": VALUE}, optional={"yaw": VALUE}), JUNK
        ),
        "goal": st.one_of(st.fixed_dictionaries({"x": VALUE, "y": VALUE}), JUNK),
    },
)
ANY_JSON = st.recursive(
    st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=5)),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=10,
)


def runs(world: World) -> None:
    """An env on ``world``: reset (planner and distance field on), a few steps. The reset may
    still refuse the world with a WorldError: whether a robot fits (a start and goal to sample,
    a fixed start clear of obstacles) depends on the robot, which the world does not know."""
    env = NavEnv(world=world, reward="geodesic", max_episode_steps=5)
    try:
        obs, _ = env.reset(seed=0)
    except WorldError:
        return
    assert np.isfinite(obs).all()
    for _ in range(5):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert np.isfinite(obs).all() and math.isfinite(reward)
        if terminated or truncated:
            break


def accepted_or_world_error(data: object) -> None:
    try:
        world = World.from_json(json.dumps(data)) if isinstance(data, dict) else None
        if world is None:
            World.from_dict(data)
            return
    except WorldError:
        return
    runs(world)


@settings(max_examples=500, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(WORLD)
def test_a_world_dict_is_accepted_and_runs_or_is_a_world_error(data: dict) -> None:
    accepted_or_world_error(data)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(ANY_JSON)
def test_any_json_value_is_a_world_error_unless_a_world(data: object) -> None:
    accepted_or_world_error(data)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.text(max_size=60))
def test_any_object_text_is_a_world_or_a_world_error(text: str) -> None:
    try:
        world = World.from_json("{" + text)
    except WorldError:
        return
    runs(world)
