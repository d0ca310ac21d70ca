"""Evaluation metrics on scripted policies whose outcomes are known in advance."""

from __future__ import annotations

import numpy as np
import pytest

from lab.server import ExperimentConfig, evaluate

BEAMS = 36
JSON_KEYS = {
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_return",
    "mean_time_to_goal_s",
}


class GoalSeeker:
    """Turn towards the goal bearing (obs n+1, n+2 = sin, cos), drive when roughly facing it."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        bearing = np.arctan2(obs[:, BEAMS + 1], obs[:, BEAMS + 2])
        turn = np.clip(2.0 * bearing / 2.84, -1.0, 1.0)
        drive = np.where(np.abs(bearing) < 0.3, 1.0, -1.0)  # -1 maps to v = 0
        return np.stack([drive, turn], axis=1).astype(np.float32)


class Constant:
    def __init__(self, action: list[float]) -> None:
        self.action = np.asarray(action, np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.tile(self.action, (len(obs), 1))


def _facing_wall_world() -> dict:
    """Start at the centre facing +x, goal behind the robot: driving straight hits the wall."""
    return {
        "arena": {"width": 3.7, "height": 3.85},
        "obstacles": [],
        "start": {"x": 0.0, "y": 0.0, "yaw": 0.0},
        "goal": {"x": -1.2, "y": 0.0},
    }


def test_goal_seeker_in_empty_world_always_succeeds_with_spl_near_one():
    res = evaluate(GoalSeeker(), "empty", episodes=12, seed=3, num_envs=4)
    assert res.success_rate == 1.0
    assert res.collision_rate == res.timeout_rate == 0.0
    assert 0.95 < res.spl < 1.0  # turning on the spot first costs a little path
    assert res.mean_time_to_goal_s is not None and res.mean_time_to_goal_s > 0
    assert res.spins == 0
    assert set(res.to_dict()) == JSON_KEYS


def test_driving_straight_into_a_wall_is_always_a_collision():
    res = evaluate(Constant([1.0, 0.0]), _facing_wall_world(), episodes=3)
    assert (res.collision_rate, res.success_rate, res.timeout_rate) == (1.0, 0.0, 0.0)
    assert res.spl == 0.0 and res.mean_time_to_goal_s is None


def test_spinning_in_place_times_out_and_is_counted_as_spinning():
    cfg = ExperimentConfig.from_dict({"env": {"max_episode_steps": 60}})
    res = evaluate(Constant([-1.0, 1.0]), "cluttered", episodes=4, config=cfg)
    assert res.timeout_rate == 1.0
    assert res.spins == 4
    still = evaluate(Constant([-1.0, 0.0]), "cluttered", episodes=2, config=cfg)
    assert still.spins == 0  # standing still is a timeout, not a spin


@pytest.mark.parametrize("num_envs", [1, 5])
def test_same_seed_gives_the_same_episodes_whatever_the_batch(num_envs):
    ref = evaluate(GoalSeeker(), "cluttered", episodes=6, seed=11, num_envs=3)
    res = evaluate(GoalSeeker(), "cluttered", episodes=6, seed=11, num_envs=num_envs)
    assert res.records == ref.records
    other = evaluate(GoalSeeker(), "cluttered", episodes=6, seed=12, num_envs=num_envs)
    assert [r.ret for r in other.records] != [r.ret for r in ref.records]


def _single_env_episode(cfg: ExperimentConfig, world, seed: int) -> tuple[str, float, int]:
    """One episode on its own NavEnv, driven by GoalSeeker: (outcome, return, length)."""
    env = cfg.make_eval_env(world)
    obs, _ = env.reset(seed=seed, options={"world": world})
    ret, length, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(GoalSeeker().act(obs[None])[0])
        ret, length, done = ret + reward, length + 1, terminated or truncated
    return info["outcome"] or "timeout", ret, length


def test_the_pooled_episodes_are_those_of_single_navenvs():
    """The pool (one NavVecEnv, envs reset one by one) runs episode i exactly as a NavEnv
    reset with episode_seed(seed, i) in worlds[i % len] does: outcome, return, length."""
    from lab.server.evaluate import episode_seed

    cfg = ExperimentConfig.from_dict({"env": {"max_episode_steps": 150}})
    worlds = ["cluttered", "random", "moving"]
    res = evaluate(GoalSeeker(), worlds, episodes=9, seed=5, num_envs=4, config=cfg)
    for r in res.records:
        world = worlds[r.index % len(worlds)]
        ref = _single_env_episode(cfg, world, episode_seed(5, r.index))
        assert (r.outcome, r.ret, r.length) == ref, r
    assert len({r.outcome for r in res.records}) > 1  # not a trivially uniform set


def test_rates_sum_to_one_over_several_worlds():
    res = evaluate(GoalSeeker(), ["cluttered", "escape"], episodes=6, seed=0)
    assert res.success_rate + res.collision_rate + res.timeout_rate == pytest.approx(1.0)
    assert [r.world for r in res.records] == [0, 1, 0, 1, 0, 1]


def test_bad_world_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="'moon' is neither a file nor a preset"):
        evaluate(GoalSeeker(), "moon", episodes=1)
    with pytest.raises(FileNotFoundError, match="world file not found"):
        evaluate(GoalSeeker(), str(tmp_path / "w.json"), episodes=1)
    with pytest.raises(FileNotFoundError, match="no world files"):
        evaluate(GoalSeeker(), tmp_path, episodes=1)
