"""World model: presets, JSON round trips, procedural layouts and clear errors."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lab.sim import Arena, Box, Circle, Point, Polygon, Pose, Segment, World, WorldError


def test_presets_are_saved_json_and_load() -> None:
    assert World.presets() == ["empty", "cluttered", "escape", "random", "moving", "mixed"]
    for name in World.presets():
        text = resources.files("lab.sim").joinpath("worlds").joinpath(f"{name}.json").read_text()
        assert World.from_json(text) == World.preset(name)
        assert World.preset(name).arena == Arena(3.7, 3.85)


def test_thesis_worlds_have_spec_numbers() -> None:
    cluttered = World.preset("cluttered")
    assert Box(0.184, 0.422, 0.081, 0.732, 0.604) in cluttered.obstacles
    assert Box(0.979, -0.493, 0.424, 0.178, 1.183) in cluttered.obstacles
    assert Circle(-0.293, -1.061, 0.239) in cluttered.obstacles
    assert Circle(0.437, 1.638, 0.169) in cluttered.obstacles
    escape = World.preset("escape")
    assert Box(-0.077, 0.299, 0.071, 1.6, 0.642) in escape.obstacles
    assert Box(-0.023, -0.607, 0.032, 2.432, -1.249) in escape.obstacles
    assert Circle(0.101, 1.452, 0.206) in escape.obstacles
    assert Circle(1.0, -1.0, 0.138) in escape.obstacles
    assert escape.start == Pose(-1.0, 0.0, 0.0) and escape.goal == Point(1.0, 1.0)
    assert cluttered.start is None and cluttered.goal is None
    assert World.preset("moving").moving and not cluttered.moving


def test_random_preset_is_procedural_and_a_seed_fixes_one_layout() -> None:
    assert World.preset("random").procedural
    a, b, c = (
        World.preset("random", seed=1),
        World.preset("random", seed=1),
        World.preset("random", seed=2),
    )
    assert not a.procedural and a == b and a.obstacles != c.obstacles
    assert all(isinstance(o, Circle | Box) for o in a.obstacles) and len(a.obstacles) >= 4


coord = st.floats(-1.5, 1.5, allow_nan=False)
size = st.floats(0.01, 1.0)
obstacle = st.one_of(
    st.builds(Circle, coord, coord, size),
    st.builds(Box, coord, coord, size, size, st.floats(-3.14, 3.14)),
    st.builds(Segment, coord, coord, st.floats(1.6, 1.8), coord, st.floats(0.0, 0.1)),
    st.builds(lambda x, y, s: Polygon(((x, y), (x + s, y), (x, y + s))), coord, coord, size),
)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    obstacles=st.lists(obstacle, max_size=6),
    start=st.none() | st.builds(Pose, coord, coord),
    goal=st.none() | st.builds(Point, coord, coord),
)
def test_json_round_trip(obstacles: list, start: Pose | None, goal: Point | None) -> None:
    apart = start is None or goal is None or math.hypot(goal.x - start.x, goal.y - start.y) >= 1e-6
    assume(apart)  # World refuses a goal within 1e-6 m of the start
    world = World(Arena(3.7, 3.85), obstacles, start, goal, name="w")
    assert World.from_json(world.to_json()) == world
    assert World.from_dict(json.loads(json.dumps(world.to_dict()))) == world


def test_issue_example_loads_and_saves(tmp_path) -> None:
    d = {
        "name": "cluttered",
        "arena": {"width": 3.7, "height": 3.85},
        "obstacles": [
            {"kind": "circle", "x": -0.293, "y": -1.061, "radius": 0.239},
            {"kind": "box", "x": 0.184, "y": 0.422, "width": 0.081, "height": 0.732, "yaw": 0.604},
            {"kind": "polygon", "points": [[0.0, 0.0], [0.3, 0.0], [0.1, 0.4]]},
            {"kind": "circle", "x": 0.5, "y": -0.5, "radius": 0.1, "velocity": [0.1, 0.05]},
        ],
        "start": {"x": -1.0, "y": 0.0, "yaw": 0.0},
        "goal": {"x": 1.0, "y": 1.0},
    }
    world = World.from_dict(d)
    assert world.obstacles[3].velocity == (0.1, 0.05)
    path = tmp_path / "w.json"
    world.save(path)
    assert World.from_json(path) == world == World.from_json(str(path))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["obstacles"][0].update(radius=-1), r"obstacles\[0\]\.radius: must be > 0"),
        (lambda d: d["obstacles"][1].update(width="wide"), r"obstacles\[1\]\.width: must be a num"),
        (lambda d: d["obstacles"][0].update(kind="star"), r"obstacles\[0\]\.kind: must be one of"),
        (lambda d: d["obstacles"][1].pop("height"), r"obstacles\[1\]\.height: missing"),
        (
            lambda d: d["obstacles"].append({"kind": "polygon", "points": [[0, 0], [1, 1]]}),
            r"obstacles\[2\]\.points: must be a list of at least 3",
        ),
        (
            lambda d: d["obstacles"].append(
                {"kind": "circle", "x": 1.8, "y": 0, "radius": 0.2, "velocity": [0.1, 0]}
            ),
            r"obstacles\[2\]: a moving obstacle must start fully inside",
        ),
        (lambda d: d["arena"].update(height=0), r"arena\.height: must be > 0"),
        (lambda d: d.pop("arena"), r"arena: missing"),
        (lambda d: d.update(start={"x": 5.0, "y": 0.0}), r"start: .* outside the arena"),
        (lambda d: d.update(goal={"x": 0.0}), r"goal\.y: missing"),
        (lambda d: d.update(version=2), r"version: must be 1"),
        (lambda d: d.update(colour="red"), r"colour: unknown field"),
        (
            lambda d: d["obstacles"][0].update(velocty=[1, 0]),
            r"obstacles\[0\]\.velocty: unknown field",
        ),
        (lambda d: d["obstacles"][1].update(radius=3), r"obstacles\[1\]\.radius: unknown field"),
        (lambda d: d["arena"].update(depth=1), r"arena\.depth: unknown field"),
        (lambda d: d.update(start={"x": 0, "y": 0, "heading": 1}), r"start\.heading: unknown"),
        (lambda d: d.update(goal={"x": 0, "y": 0, "yaw": 1}), r"goal\.yaw: unknown field"),
    ],
)
def test_bad_worlds_name_the_field(mutate, message: str) -> None:
    d = World.preset("cluttered").to_dict()
    d["obstacles"] = [
        {"kind": "circle", "x": 0, "y": 0, "radius": 0.2},
        {"kind": "box", "x": 1, "y": 0, "width": 0.2, "height": 0.2},
    ]
    mutate(d)
    with pytest.raises(WorldError, match=message):
        World.from_dict(d)


def test_bad_files() -> None:
    with pytest.raises(WorldError, match="invalid JSON"):
        World.from_json('{"arena": ')
    with pytest.raises(FileNotFoundError, match="world file not found"):
        World.from_json("/nonexistent/world.json")
    with pytest.raises(WorldError, match="unknown preset"):
        World.preset("maze")


def test_regenerate_draws_from_the_given_rng() -> None:
    base = World.preset("random")
    a = base.regenerate(np.random.default_rng(5))
    assert a == base.regenerate(np.random.default_rng(5)) and a.obstacles != base.obstacles
