"""World limits (lab.sim.world): what validation refuses, naming the limit, and the cost bound
they buy — the worst valid world plans and builds its distance field within a fixed time and
memory."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import pytest

from lab.sim import World, WorldError
from lab.sim.world import MAX_ARENA_SIDE, MAX_OBSTACLES, MAX_VERTICES

#: The bound the worst valid world must keep (one planner call, one distance field, after the
#: kernels are compiled), on this 2-core machine shared by several test runs: generous against
#: the ~0.5 s and the few MB it takes here.
PLAN_BOUND_S = 10.0
MEMORY_BOUND_MB = 200


def _world(arena: float = 4.0, obstacles: list | None = None, **extra) -> dict:
    return {"arena": {"width": arena, "height": arena}, "obstacles": obstacles or [], **extra}


def _box(x: float, y: float, size: float = 0.2) -> dict:
    return {"kind": "box", "x": x, "y": y, "width": size, "height": size, "yaw": 0.3}


@pytest.mark.parametrize(
    ("world", "message"),
    [
        (_world(arena=2000.0), f"arena.width: must be <= {MAX_ARENA_SIDE:g} m, got 2000"),
        (_world(arena=1e308), "arena.width: must be <= 20 m"),
        (_world(obstacles=[_box(0, 0)] * 100_000), "obstacles: at most 50 obstacles, got 100000"),
        (
            _world(arena=20.0, obstacles=[_box(i - 12.0, 0.0) for i in range(25)]),
            f"obstacles: at most {MAX_VERTICES} vertices in all",
        ),
        (
            _world(obstacles=[_box(0, 0), {"kind": "circle", "x": 9.0, "y": 0.0, "radius": 0.5}]),
            "obstacles[1]: lies entirely outside the arena (|x| <= 2, |y| <= 2)",
        ),
        (
            _world(obstacles=[{"kind": "box", "x": 0, "y": 0, "width": 1e300, "height": 1}]),
            "obstacles[0]: must lie within |x|, |y| <= 20 m",
        ),
        (
            _world(
                obstacles=[
                    {"kind": "circle", "x": 0, "y": 0, "radius": 0.1, "velocity": [1e300, 0]}
                ]
            ),
            "obstacles[0].velocity: speed must be <= 5",
        ),
        (
            _world(start={"x": 1.0, "y": 1.0}, goal={"x": 1.0, "y": 1.0}),
            "goal: must differ from the start (both at (1, 1))",
        ),
    ],
)
def test_validation_refuses_naming_the_limit(world: dict, message: str) -> None:
    start = time.monotonic()
    with pytest.raises(WorldError) as err:
        World.from_dict(world)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert time.monotonic() - start < 1.0  # refused before anything costly is built


def test_presets_are_within_the_limits() -> None:
    for name in World.presets():
        world = World.preset(name, seed=1 if name == "random" else None)
        assert len(world.obstacles) <= MAX_OBSTACLES


def worst_valid_world() -> dict:
    """The costliest world the limits allow for the planner: the largest arena, as many boxes
    as the vertex budget leaves after four walls that shut the goal in (so that A* expands
    every node before it gives up), spread evenly between start and goal."""
    side, walls = MAX_ARENA_SIDE, 4
    n = (MAX_VERTICES - 2 * walls) // 4
    k = math.ceil(math.sqrt(n))
    step, hw = side / (k + 1), side / 2
    boxes = [
        _box(-hw + step * (i % k + 1), -hw + step * (i // k + 1), step * 0.4) for i in range(n)
    ]
    gx = gy = hw - step / 2
    d = step * 0.45
    corners = [(gx - d, gy - d), (gx + d, gy - d), (gx + d, gy + d), (gx - d, gy + d)]
    segs = [{"kind": "segment", "x1": a[0], "y1": a[1], "x2": b[0], "y2": b[1]}
            for a, b in zip(corners, corners[1:] + corners[:1], strict=True)]  # fmt: skip
    start = {"x": -hw + step / 2, "y": -hw + step / 2}
    return _world(arena=side, obstacles=boxes + segs, start=start, goal={"x": gx, "y": gy})


PROBE = """
import json, resource, sys, time, tracemalloc
from lab.sim import World
from lab.sim.geometry import compile_world
from lab.sim.geodesic import goal_distance_field
from lab.sim.planning import shortest_path_length
world = World.from_dict(json.loads(sys.argv[1]))
small = World.preset("cluttered")  # compile the kernels first: their cost is not the world's
shortest_path_length(small, (-1.0, 0.0), (1.0, 1.0), 0.1)
goal_distance_field(compile_world(small, static_only=True), (1.0, 1.0), 0.1)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
tracemalloc.start()
t = time.perf_counter()
length = shortest_path_length(world, world.start, world.goal, 0.105)
plan = time.perf_counter() - t
t = time.perf_counter()
field = goal_distance_field(compile_world(world, static_only=True), (0.0, 0.0), 0.105)
build = time.perf_counter() - t
peak = tracemalloc.get_traced_memory()[1] / 2**20
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"length": length, "plan_s": plan, "field_s": build, "cells": field.size,
                  "peak_mb": peak, "rss_growth_mb": rss - rss0}))
"""


def test_the_worst_valid_world_costs_a_bounded_time_and_memory() -> None:
    world = worst_valid_world()
    World.from_dict(world)  # valid: exactly at the limits
    assert sum(4 if o["kind"] == "box" else 2 for o in world["obstacles"]) == MAX_VERTICES
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(world)], capture_output=True,
                         text=True, timeout=300, check=True)  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["length"] == math.inf  # the goal is walled in: the planner searched everything
    assert got["plan_s"] < PLAN_BOUND_S, got
    assert got["field_s"] < PLAN_BOUND_S, got
    assert got["cells"] <= (MAX_ARENA_SIDE / 0.05) ** 2
    assert got["peak_mb"] < MEMORY_BOUND_MB and got["rss_growth_mb"] < MEMORY_BOUND_MB, got
