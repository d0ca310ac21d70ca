"""Stress and goal maps: the batched rollouts equal single-env episodes, cells and rates."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lab.server import checkpoint_config, load_policy
from lab.server.stress import (
    BLOCKED,
    GOAL,
    OUTCOME_CODES,
    GridSpec,
    goal_map,
    rollouts,
    stress_map,
)
from lab.sim import NavEnv, World

SHIPPED = Path(__file__).resolve().parents[2] / "lab/policies/cluttered.pt"
GOAL_XY = {"x": 1.0, "y": 1.0}


class Seeker:
    """Turns towards the goal bearing and drives: elementwise numpy, so each row's action is
    the same whatever the batch (a torch MLP's batch-of-one path rounds differently)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        bearing = np.arctan2(obs[:, -4], obs[:, -3])
        forward = np.where(np.abs(bearing) < 0.5, 1.0, -1.0)
        return np.stack([forward, np.clip(2.0 * bearing, -1.0, 1.0)], axis=1).astype(np.float32)


class Recorded:
    """Plays back a list of actions, one per step."""

    def __init__(self, actions: np.ndarray) -> None:
        self._actions = iter(actions)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return next(self._actions)[None]


def single_episode(policy, world, start, goal, env_kwargs, seed):
    """(outcome code, steps, return) of one NavEnv episode, stepped one observation at a time."""
    env = NavEnv(world=world, **{"shortest_path": False, **env_kwargs})
    obs, _ = env.reset(seed=seed, options={"start": start, "goal": goal})
    total, t = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs[None])[0])
        total, t = total + reward, t + 1
        if terminated or truncated:
            return OUTCOME_CODES[info["outcome"] or "timeout"], t, total


@pytest.fixture(scope="module")
def shipped():
    return load_policy(SHIPPED), checkpoint_config(SHIPPED).env_kwargs()


@pytest.mark.parametrize("who", ["seeker", "shipped"])
def test_stress_map_equals_single_env_episodes(shipped, who: str) -> None:
    """Every cell's outcome and length is what NavEnv gives for that start (seed + index):
    with a batch-invariant controller, and with the shipped policy's recorded actions."""
    policy, kwargs = shipped
    if who == "seeker":
        policy = Seeker()
    world = World.preset("cluttered")
    grid = GridSpec(nx=6, ny=5, headings=2)
    m = stress_map(policy, world, GOAL_XY, kwargs, grid, seed=7)
    assert m is not None and m.outcome.shape == (5, 6, 2)
    assert 0 < m.episodes < 60  # some cells are under obstacles
    assert {int(v) for v in np.unique(m.outcome)} >= {BLOCKED, GOAL}
    i = 0
    for iy in range(5):
        for ix in range(6):
            if m.outcome[iy, ix, 0] == BLOCKED:
                assert (m.outcome[iy, ix] == BLOCKED).all() and (m.steps[iy, ix] == 0).all()
                continue
            for k in range(2):
                start, goal = m.episode(ix, iy, k)
                actions = m.actions(ix, iy, k)
                assert len(actions) == m.steps[iy, ix, k]
                single = Recorded(actions) if who == "shipped" else policy
                code, steps, _ = single_episode(single, world, start, goal, kwargs, 7 + i)
                assert (m.outcome[iy, ix, k], m.steps[iy, ix, k]) == (code, steps), (ix, iy, k)
                i += 1
    assert i == m.episodes
    if who == "seeker":  # it drives straight into obstacles from some cells
        assert m.count("collision") > 0
    assert m.success_rate == pytest.approx(m.count("goal") / m.episodes)


def test_rollouts_returns_and_paths_equal_single_env(shipped) -> None:
    _, kwargs = shipped
    policy = Seeker()
    world = World.preset("escape")
    starts = [{"x": -1.2, "y": -0.6, "yaw": 0.3}, {"x": 0.3, "y": -1.5, "yaw": 2.0}]
    goals = [{"x": 1.0, "y": 1.1}, {"x": -1.0, "y": 1.1}]
    run = rollouts(policy, world, starts, goals, kwargs, seed=3, record_paths=True)
    assert run is not None and run.paths is not None
    for i in range(2):
        code, steps, ret = single_episode(policy, world, starts[i], goals[i], kwargs, 3 + i)
        assert (run.outcome[i], run.steps[i]) == (code, steps)
        assert run.returns[i] == pytest.approx(ret, rel=1e-9)
        np.testing.assert_allclose(run.paths[0, i], [starts[i]["x"], starts[i]["y"]], atol=1e-6)
    assert run.paths.shape == (int(run.steps.max()) + 1, 2, 2)


def test_goal_map_cells_are_goals_from_one_start(shipped) -> None:
    policy, kwargs = shipped
    world = World.preset("empty")
    start = {"x": -1.0, "y": 0.0, "yaw": 0.0}
    m = goal_map(policy, world, start, kwargs, GridSpec(nx=4, ny=4))
    assert m is not None and m.outcome.shape == (4, 4, 1) and m.kind == "goal"
    assert m.episodes == 16  # the empty arena: every cell is free
    s, g = m.episode(3, 2)
    assert s == start and g == {"x": float(m.xs[3]), "y": float(m.ys[2])}
    code, steps, _ = single_episode(Recorded(m.actions(3, 2)), world, s, g, kwargs, 2 * 4 + 3)
    assert (m.outcome[2, 3, 0], m.steps[2, 3, 0]) == (code, steps)
    assert m.success_rate > 0.8  # the shipped policy drives the empty arena


def test_cell_lookup_and_cancel(shipped) -> None:
    policy, kwargs = shipped
    world = World.preset("empty")
    m = stress_map(policy, world, GOAL_XY, kwargs, GridSpec(nx=4, ny=4, headings=1))
    assert m is not None
    assert m.cell_at(float(m.xs[1]), float(m.ys[3])) == (1, 3)
    assert m.cell_at(world.arena.width, 0.0) is None
    assert stress_map(policy, world, GOAL_XY, kwargs, cancel=lambda: True) is None


def test_bad_grid_and_goal_name_the_field(shipped) -> None:
    policy, kwargs = shipped
    with pytest.raises(ValueError, match=r"grid.nx: must be a whole number in 2..64, got 1"):
        GridSpec(nx=1)
    with pytest.raises(ValueError, match=r"grid.headings: must be a whole number in 1..8"):
        GridSpec(headings=0)
    with pytest.raises(ValueError, match=r"^goal: .*outside the arena"):
        stress_map(policy, World.preset("empty"), {"x": 9.0, "y": 0.0}, kwargs)


def test_blocked_world_has_no_rate(shipped) -> None:
    policy, kwargs = shipped
    world = World.from_dict(
        {
            "version": 1,
            "arena": {"width": 2.0, "height": 2.0},
            "obstacles": [{"kind": "box", "x": 0.0, "y": -0.3, "width": 2.0, "height": 1.4}],
        }
    )
    m = stress_map(policy, world, {"x": 0.0, "y": 0.75}, kwargs, GridSpec(nx=2, ny=2))
    assert m is not None and m.episodes == 0 and math.isnan(m.success_rate)
