"""lab.sim.eval_worlds: the evaluation-only generators are deterministic and make valid worlds.

Rooms with doorways: the same seed gives the same world; every free place is reachable from
every other (each room through its doors: the geodesic field from one free cell reaches every
free cell); episodes get start/goal pairs joined by a collision-free path. The large arena:
twice the side, obstacles of `random_layout`'s kinds, within the world format's limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import NavEnv, Segment, World
from lab.sim.eval_worlds import LARGE_ARENA, THESIS_ARENA, large_world, rooms_world
from lab.sim.geodesic import CELL, free_mask, goal_distance_field
from lab.sim.geometry import compile_world

SEEDS = range(700_000, 700_025)
BURGER, WAFFLE = 0.105, 0.19


@pytest.mark.parametrize("make", [rooms_world, large_world])
def test_the_same_seed_gives_the_same_world(make) -> None:
    assert make(12).to_dict() == make(12).to_dict()
    assert make(12).to_dict() != make(13).to_dict()
    again = World.from_dict(make(5).to_dict())  # valid in the world format, round trip
    assert again.to_dict() == make(5).to_dict()


def test_rooms_have_walls_with_doors_in_the_thesis_arena() -> None:
    counts = []
    for seed in SEEDS:
        world = rooms_world(seed)
        assert world.arena == THESIS_ARENA and not world.procedural and world.start is None
        walls = [o for o in world.obstacles if isinstance(o, Segment)]
        assert walls and all(0.04 <= w.thickness <= 0.1 for w in walls)
        counts.append(len(walls))
    assert min(counts) < max(counts)  # several grids of rooms


@pytest.mark.parametrize("radius", [BURGER, WAFFLE])
def test_every_free_place_in_rooms_is_reachable(radius: float) -> None:
    for seed in SEEDS:
        geom = compile_world(rooms_world(seed), static_only=True)
        free = free_mask(geom, radius)
        ny, nx = free.shape
        j, i = np.argwhere(free)[0]
        goal = (-0.5 * (nx - 1) * CELL + i * CELL, -0.5 * (ny - 1) * CELL + j * CELL)
        field = goal_distance_field(geom, goal, radius)
        assert np.isfinite(field[free]).all(), f"rooms_world({seed}): a room is cut off"


def test_rooms_episodes_get_reachable_start_goal_pairs() -> None:
    env = NavEnv("empty")
    for k, seed in enumerate(SEEDS):
        _, info = env.reset(seed=k, options={"world": rooms_world(seed)})
        assert math.isfinite(info["shortest_path"]) and info["shortest_path"] > 0


def test_the_large_arena_is_twice_the_side_with_scattered_obstacles() -> None:
    assert (LARGE_ARENA.width, LARGE_ARENA.height) == (7.4, 7.7)
    for seed in range(800_000, 800_010):
        world = large_world(seed)
        assert world.arena == LARGE_ARENA and 12 <= len(world.obstacles) <= 24
        assert {o.kind for o in world.obstacles} == {"circle", "box"}
