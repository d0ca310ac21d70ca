"""Procedural layouts (lab.sim.layouts): the `mixed` family and `mixed_presets`, the
generalist's training layouts.

Each layout is a pure function of its RNG, within the world format's limits, of every family,
and connected: a start and a goal anywhere free are joined by a collision-free path. (That the
`scatter` generator still draws the `random` preset's committed held-out layouts is
tests/server/test_heldout_sets.py's.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import NavEnv, World, WorldError
from lab.sim.episodes import free_points
from lab.sim.layouts import (
    FAMILIES,
    PRESET_LAYOUTS,
    PRESET_SHARE,
    THESIS_ARENA,
    mixed_layout,
    mixed_presets_layout,
)
from lab.sim.planning import shortest_path_length
from lab.sim.shapes import Segment

BURGER = 0.105


def _layouts(n: int, seed: int = 0) -> list[World]:
    rng = np.random.default_rng(seed)
    return [World(*mixed_layout(THESIS_ARENA, rng)) for _ in range(n)]


def test_mixed_layouts_are_seeded_and_valid_worlds() -> None:
    first, again = _layouts(200), _layouts(200)
    assert [w.to_dict() for w in first] == [w.to_dict() for w in again]
    sides = [w.arena.width for w in first]
    assert min(sides) >= 3.0 and max(sides) <= 2.0 * 3.7 + 1e-9
    assert max(sides) > 5.5  # the large family
    assert any(isinstance(o, Segment) for w in first for o in w.obstacles)  # walls, traps
    assert any(o.velocity is not None for w in first for o in w.obstacles)  # movers
    assert len(FAMILIES) == 5 and math.isclose(sum(FAMILIES.values()), 1.0)


def test_mixed_layouts_keep_start_and_goal_joined() -> None:
    rng = np.random.default_rng(1)
    unreachable = 0
    for world in _layouts(60, seed=2):
        hw, hh = world.arena.width / 2 - 0.25, world.arena.height / 2 - 0.25
        points = rng.uniform((-hw, -hh), (hw, hh), (40, 2))
        free = points[free_points(world, points, BURGER + 0.1)]
        for a, b in zip(free[:5], free[5:10], strict=False):
            unreachable += not math.isfinite(
                shortest_path_length(world, tuple(a), tuple(b), BURGER)
            )
    assert unreachable == 0


def test_the_mixed_preset_trains_on_a_fresh_layout_every_episode() -> None:
    env = NavEnv("mixed", shortest_path=False)
    arenas = set()
    for seed in range(8):
        env.reset(seed=seed)
        arenas.add(env.unwrapped.world.arena)
    assert len(arenas) == 8
    assert World.preset("mixed").generator == "mixed"
    assert World.from_dict(World.preset("mixed").to_dict()) == World.preset("mixed")


def test_an_unknown_generator_names_the_field() -> None:
    with pytest.raises(WorldError, match="generator: unknown generator 'maze'"):
        World.from_dict({"arena": {"width": 3, "height": 3}, "generator": "maze"})


def test_mixed_presets_lays_out_a_preset_world_in_its_share_of_episodes() -> None:
    def draw(seed: int) -> list[World]:
        rng = np.random.default_rng(seed)
        return [World(*mixed_presets_layout(THESIS_ARENA, rng)) for _ in range(800)]

    worlds = draw(3)
    assert [w.to_dict() for w in worlds] == [w.to_dict() for w in draw(3)]
    presets = {name: World.preset(name) for name in PRESET_LAYOUTS}
    drawn = {name: 0 for name in PRESET_LAYOUTS}
    for world in worlds:
        for name, preset in presets.items():
            drawn[name] += (world.arena, world.obstacles) == (preset.arena, preset.obstacles)
    share = sum(drawn.values()) / len(worlds)
    assert abs(share - PRESET_SHARE) < 0.05, share  # 800 draws: sd 1.5 points
    assert min(drawn.values()) > 0.2 * PRESET_SHARE * len(worlds)  # each preset, uniformly
    assert len({w.arena for w in worlds}) > 0.7 * len(worlds)  # the rest: fresh mixed arenas
