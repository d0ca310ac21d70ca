"""NavEnv: the Gymnasium contract, registration, options, info and determinism."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lab.sim
from lab.sim import ENV_ID, NavEnv, World, WorldError


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"world": "random", "lidar_noise_std": 0.01},
        {"world": "moving", "robot": "waffle_pi", "allow_reverse": True, "lidar_beams": 360},
        {"previous_action": False, "reward": "geodesic"},
    ],
)
def test_check_env(kwargs: dict) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        check_env(NavEnv(**kwargs), skip_render_check=True)


def test_make_with_the_documented_kwargs(tmp_path) -> None:
    path = tmp_path / "escape.json"
    World.preset("escape").save(path)
    for world in ("cluttered", str(path), World.preset("empty").to_dict()):
        env = gym.make(
            ENV_ID,
            world=world,
            robot="burger",
            lidar_beams=24,
            lidar_noise_std=0.0,
            reward={"goal": 1.0, "collision": -1.0},
            max_episode_steps=5,  # gymnasium's TimeLimit, outside the env: reports "timeout"
            dt=0.1,
        )
        obs, info = env.reset(seed=3)
        assert obs.shape == (29,) and env.unwrapped.beam_angles.shape == (24,)
        for _ in range(5):
            _, _, terminated, truncated, info = env.step(np.array([-1.0, 0.2], np.float32))
        assert truncated and not terminated and info["outcome"] == "timeout"


def test_previous_action_false_leaves_the_last_two_entries_out() -> None:
    full = gym.make(ENV_ID, world="cluttered", lidar_beams=24)
    short = gym.make(ENV_ID, world="cluttered", lidar_beams=24, previous_action=False)
    venv = lab.sim.NavVecEnv(2, "cluttered", lidar_beams=24, previous_action=False)
    assert short.observation_space.shape == venv.single_observation_space.shape == (27,)
    assert full.observation_space.shape == (29,)
    a, _ = full.reset(seed=5)
    b, _ = short.reset(seed=5)
    np.testing.assert_array_equal(a[:27], b)
    for _ in range(5):
        action = np.array([0.7, -0.3], np.float32)
        a, b = full.step(action)[0], short.step(action)[0]
        np.testing.assert_array_equal(a[:27], b)
        assert b in short.observation_space and tuple(a[27:]) == pytest.approx((0.7, -0.3))
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 27)
    with pytest.raises(ValueError, match="previous_action: must be True or False"):
        NavEnv(previous_action="no")


def test_own_step_limit_truncates_with_timeout() -> None:
    env = NavEnv("empty", max_episode_steps=3)
    env.reset(seed=0)
    results = [env.step(np.array([-1.0, 0.0], np.float32)) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True]
    assert [r[4]["outcome"] for r in results] == [None, None, "timeout"]


def test_reset_places_the_robot_exactly_and_reports_info() -> None:
    env = NavEnv("cluttered")
    obs, info = env.reset(
        seed=0, options={"start": {"x": -1.0, "y": 0.2, "yaw": 2.0}, "goal": {"x": 1.2, "y": 1.0}}
    )
    assert env.unwrapped.pose == (-1.0, 0.2, 2.0) == info["pose"]
    assert env.unwrapped.goal == (1.2, 1.0)
    d = math.hypot(2.2, 0.8)
    assert info["distance_to_goal"] == pytest.approx(d)
    assert info["shortest_path"] >= d - 1e-9 and math.isfinite(info["shortest_path"])
    assert info["path_length"] == 0.0 and info["outcome"] is None
    assert info["ranges"].dtype == np.float32 and info["ranges"].shape == (36,)
    np.testing.assert_allclose(obs[:36], info["ranges"] / 3.5, rtol=1e-6)
    bearing = math.atan2(0.8, 2.2) - 2.0
    np.testing.assert_allclose(
        obs[36:],
        [d / 5.0, math.sin(bearing), math.cos(bearing), 0.0, 0.0],  # goal_range: 5 m
        atol=1e-6,
    )
    np.testing.assert_allclose(env.unwrapped.beam_angles, 2 * np.pi * np.arange(36) / 36, rtol=1e-6)
    obs, _, _, _, info = env.step(np.array([0.5, -0.25], np.float32))
    np.testing.assert_allclose(obs[-2:], [0.5, -0.25])
    assert set(info["reward_terms"]) == set(lab.sim.REWARD_TERMS)


def test_sampled_starts_are_free_and_goals_far() -> None:
    env = NavEnv("cluttered")
    for seed in range(30):
        _, info = env.reset(seed=seed)
        assert info["ranges"].min() > 0.105 + 0.09  # 0.1 m clearance (beams see less)
        assert info["distance_to_goal"] >= 1.0 and math.isfinite(info["shortest_path"])


def test_seeded_determinism() -> None:
    def rollout(seed: int) -> np.ndarray:
        env = NavEnv("random", lidar_noise_std=0.02)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(200):
            obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append(obs)
            if terminated or truncated:
                out.append(env.reset()[0])
        return np.array(out)

    a, b, c = rollout(7), rollout(7), rollout(8)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_procedural_world_changes_every_episode() -> None:
    env = NavEnv("random")
    env.reset(seed=1)
    first = env.unwrapped.world.obstacles
    env.reset()
    assert env.unwrapped.world.obstacles != first and env.unwrapped.world.procedural


def test_set_world_keeps_the_robot() -> None:
    env = NavEnv("empty")
    env.reset(seed=0, options={"start": {"x": 0.0, "y": 0.0}, "goal": {"x": 1.0, "y": 1.0}})
    env.step(np.array([1.0, 0.0], np.float32))
    pose = env.unwrapped.pose
    env.unwrapped.set_world(
        {
            "arena": {"width": 3.7, "height": 3.85},
            "obstacles": [{"kind": "circle", "x": 0.5, "y": 0.0, "radius": 0.1}],
        }
    )
    assert env.unwrapped.pose == pose
    env.unwrapped.world = World.preset("empty")  # plain assignment does the same
    assert env.unwrapped.world == World.preset("empty") and env.unwrapped.pose == pose
    env.unwrapped.set_world(
        {
            "arena": {"width": 3.7, "height": 3.85},
            "obstacles": [{"kind": "circle", "x": 0.5, "y": 0.0, "radius": 0.1}],
        }
    )
    _, _, _, _, info = env.step(np.array([-1.0, 0.0], np.float32))
    assert info["ranges"][0] == pytest.approx(0.5 - 0.1 - 0.022, abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lidar_beams": 0}, "lidar_beams: must be an integer in"),
        ({"lidar_range": (1.0, 0.5)}, "lidar_range: must satisfy"),
        ({"robot": "roomba"}, "robot: must be one of"),
        ({"dt": 0.0}, "dt: must be > 0"),
        ({"max_episode_steps": 0}, "max_episode_steps: must be a positive integer"),
        ({"world": "nowhere"}, "world file not found"),
        ({"reward": "dense"}, "reward: unknown preset"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict, message: str) -> None:
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        NavEnv(**kwargs)


def test_bad_reset_options() -> None:
    env = NavEnv("cluttered")
    with pytest.raises(WorldError, match=r"start: .* in collision"):
        env.reset(options={"start": {"x": -0.293, "y": -1.061}})
    with pytest.raises(WorldError, match=r"goal: .* outside the arena"):
        env.reset(options={"goal": {"x": 9.0, "y": 0.0}})
    with pytest.raises(ValueError, match=r"options.speed: unknown"):
        env.reset(options={"speed": 1})


def test_procedural_layouts_are_redrawn_around_a_fixed_start() -> None:
    random = World.preset("random").to_dict()
    random["start"], random["goal"] = {"x": 0.0, "y": 0.0}, {"x": 1.2, "y": 1.2}
    env = NavEnv(random)
    for seed in range(10):
        _, info = env.reset(seed=seed)
        assert info["pose"][:2] == (0.0, 0.0) and info["ranges"].min() > 0.105


def test_step_before_reset_is_an_error() -> None:
    with pytest.raises(gym.error.ResetNeeded):
        NavEnv().step(np.zeros(2, np.float32))


def test_lidar_noise_has_the_asked_sigma_on_hits_and_none_beyond_range() -> None:
    pose = {"start": {"x": 0.1, "y": -0.2, "yaw": 0.3}, "goal": {"x": 1.0, "y": 1.0}}
    clean = NavEnv("empty", lidar_beams=360).reset(seed=0, options=pose)[1]["ranges"]
    noisy = NavEnv("empty", lidar_beams=360, lidar_noise_std=0.05)
    residuals = [noisy.reset(seed=s, options=pose)[1]["ranges"] - clean for s in range(20)]
    assert np.std(residuals) == pytest.approx(0.05, rel=0.05)
    assert abs(np.mean(residuals)) < 0.005
    wide = {"arena": {"width": 10.0, "height": 10.0}, "obstacles": []}
    far = NavEnv(wide, lidar_beams=36, lidar_noise_std=0.05).reset(seed=0, options=pose)[1]
    assert (far["ranges"] == 3.5).all()  # nothing hit: the max range, not a noisy one


def test_reset_with_a_world_option_switches_the_world() -> None:
    pose = {"start": {"x": -1.0, "y": 0.0, "yaw": 0.0}, "goal": {"x": 1.0, "y": 1.0}}
    env = NavEnv("empty")
    env.reset(seed=0)
    _, info = env.reset(seed=0, options={"world": "escape", **pose})
    assert env.unwrapped.world.name == "escape"
    np.testing.assert_array_equal(info["ranges"], NavEnv("escape").reset(options=pose)[1]["ranges"])
    _, info = env.reset(seed=0, options={"world": World.preset("empty").to_dict(), **pose})
    assert env.unwrapped.world.name == "empty" and info["ranges"].min() > 0.8


def test_sampled_goals_keep_their_clearance() -> None:
    from lab.sim.geometry import clearance_np, compile_world

    env = NavEnv("cluttered")
    geom = compile_world(World.preset("cluttered"))
    goals = []
    for seed in range(100):
        env.reset(seed=seed)
        goals.append(env.unwrapped.goal)
    assert clearance_np(geom, np.array(goals)).min() >= 0.105 + 0.1 - 1e-9
