"""NavVecEnv: one batched call ≡ B single envs; Gymnasium's autoreset semantics."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from lab.sim import NavEnv, NavVecEnv

WORLDS = ["cluttered", "escape", "random", "moving"]
KW = {"lidar_noise_std": 0.01, "max_episode_steps": 60}


@pytest.mark.parametrize("reward", ["cimurs", "geodesic"])
def test_vector_env_equals_single_envs(reward: str) -> None:
    n, seed = len(WORLDS), 11
    venv = NavVecEnv(n, WORLDS, **KW, reward=reward)
    singles = [NavEnv(w, **KW, reward=reward) for w in WORLDS]
    obs, infos = venv.reset(seed=seed)
    single_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(0)
    pending = [False] * n  # NEXT_STEP: an env that just ended resets on the next step
    ended = 0
    for _ in range(400):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, infos = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                o, r, te, tr, info = env.reset()[0], 0.0, False, False, {"outcome": None}
            else:
                o, r, te, tr, info = env.step(actions[i])
            pending[i] = te or tr
            ended += pending[i]
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            assert infos["outcome"][i] == info["outcome"]
            assert infos["_outcome"][i] == (info["outcome"] is not None)
    assert ended >= 10  # the comparison crossed many episode boundaries
    assert infos["ranges"].shape == (n, 36) and infos["pose"].shape == (n, 3)
    assert set(infos["reward_terms"]) >= {"goal", "progress", "_goal"}


def test_same_step_autoreset_returns_final_obs() -> None:
    venv = NavVecEnv(3, "empty", autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=4)
    venv.reset(seed=0)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    for _ in range(3):
        obs, _, _, trunc, infos = venv.step(np.full((3, 2), [-1.0, 0.0]))
        assert not trunc.any() and "final_obs" not in infos
    obs, _, _, trunc, infos = venv.step(np.full((3, 2), [-1.0, 0.0]))
    assert trunc.all() and infos["_final_obs"].all()
    assert all(infos["final_info"]["outcome"][i] == "timeout" for i in range(3))
    assert not np.array_equal(infos["final_obs"][0], obs[0])  # obs is the new episode's first
    np.testing.assert_array_equal(obs[:, -2:], 0.0)


def test_next_step_autoreset_ignores_the_action_and_pays_nothing() -> None:
    venv = NavVecEnv(2, "empty", max_episode_steps=2, seed=5)
    venv.reset()
    venv.step(np.zeros((2, 2)))
    _, _, _, trunc, _ = venv.step(np.zeros((2, 2)))
    assert trunc.all()
    obs, rew, term, trunc, infos = venv.step(np.ones((2, 2)))
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert (infos["path_length"] == 0).all() and (obs[:, -2:] == 0).all()


def test_disabled_autoreset_and_reset_mask() -> None:
    venv = NavVecEnv(2, "empty", autoreset_mode="Disabled", max_episode_steps=1, seed=2)
    venv.reset()
    venv.step(np.zeros((2, 2)))
    _, _, _, _, infos = venv.step(np.zeros((2, 2)))
    assert (infos["path_length"] > 0.02).all()  # kept driving: nobody reset it
    pose = infos["pose"][1].copy()
    _, infos = venv.reset(options={"reset_mask": np.array([True, False])})
    assert infos["path_length"][0] == 0 and np.array_equal(infos["pose"][1], pose)


def test_seed_handling_and_errors() -> None:
    a = NavVecEnv(3, "cluttered", seed=4).reset()[0]
    b = NavVecEnv(3, "cluttered").reset(seed=4)[0]
    c = NavVecEnv(3, "cluttered").reset(seed=[4, 5, 6])[0]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    with pytest.raises(ValueError, match=r"worlds: got 2 worlds for num_envs=3"):
        NavVecEnv(3, ["empty", "escape"])
    with pytest.raises(ValueError, match=r"num_envs: must be a positive integer"):
        NavVecEnv(0)
    with pytest.raises(ValueError, match=r"seed: expected 3 seeds"):
        NavVecEnv(3).reset(seed=[1, 2])


def test_large_batch_runs_in_one_call() -> None:
    venv = NavVecEnv(1024, "cluttered", lidar_beams=360, seed=0, shortest_path=False)
    obs, _ = venv.reset()
    obs, rew, _, _, _ = venv.step(np.random.default_rng(0).uniform(-1, 1, (1024, 2)))
    assert obs.shape == (1024, 365) and obs.dtype == np.float32 and rew.shape == (1024,)
    assert venv.observation_space.contains(obs)


def test_active_mask_freezes_the_others_and_per_env_starts() -> None:
    """DISABLED autoreset: step(active=m) leaves unmasked envs exactly as they were; reset
    takes one start and goal per env from lists."""
    starts = [{"x": -1.0, "y": 0.0, "yaw": 0.0}, {"x": 1.0, "y": -1.0, "yaw": 1.5}]
    goals = [{"x": 1.0, "y": 1.0}, {"x": -1.0, "y": 1.0}]
    venv = NavVecEnv(2, "empty", autoreset_mode="Disabled", seed=0)
    _, infos = venv.reset(options={"start": starts, "goal": goals})
    np.testing.assert_allclose(infos["pose"], [[-1.0, 0.0, 0.0], [1.0, -1.0, 1.5]])
    frozen = infos["pose"][1].copy()
    _, rew, _, _, infos = venv.step(np.ones((2, 2)), active=np.array([True, False]))
    assert infos["path_length"][0] > 0 and infos["path_length"][1] == 0 and rew[1] == 0
    np.testing.assert_array_equal(infos["pose"][1], frozen)
    single = NavEnv(world="empty")
    single.reset(seed=1, options={"start": starts[1], "goal": goals[1]})
    venv.step(np.ones((2, 2)), active=np.array([False, True]))
    single.step(np.ones(2))
    np.testing.assert_array_equal(venv.sim.state[1], single.unwrapped.sim.state[0])
    other = NavVecEnv(2, "empty", seed=0)
    other.reset()
    with pytest.raises(ValueError, match=r"active: only with autoreset_mode Disabled"):
        other.step(np.zeros((2, 2)), active=np.ones(2, bool))
    with pytest.raises(ValueError, match=r"options.start: a list must hold 2 entries, got 1"):
        venv.reset(options={"start": starts[:1]})


def test_free_points_are_exactly_the_starts_reset_accepts() -> None:
    from lab.sim import World, WorldError, free_points

    world = World.preset("moving")  # circles, boxes, segments, a polygon, movers
    rng = np.random.default_rng(3)
    points = rng.uniform(-2.0, 2.0, (200, 2))  # some outside the 3.7 × 3.85 arena
    free = free_points(world, points, 0.105)
    env = NavEnv(world=world, shortest_path=False)
    accepted = []
    for x, y in points:
        try:
            env.reset(seed=0, options={"start": {"x": x, "y": y, "yaw": 0.0}, "goal": None})
            accepted.append(True)
        except WorldError as err:
            assert str(err).startswith("start")
            accepted.append(False)
    assert free.tolist() == accepted
    assert 20 < free.sum() < 190
