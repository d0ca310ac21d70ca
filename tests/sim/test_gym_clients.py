"""Gymnasium's own clients on the registered env: checker, spec round trips, make_vec, wrappers,
render and RecordVideo."""

from __future__ import annotations

import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import lab.sim
from lab.sim import ENV_ID, NavEnv, NavVecEnv, TimeoutOutcome
from lab.sim.kernels import P_MAXSTEPS


def test_check_env_on_the_made_env_and_with_rendering() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        check_env(gym.make(ENV_ID, world="empty").unwrapped)
        check_env(gym.make(ENV_ID, world="empty", render_mode="rgb_array").unwrapped)
    check_env(gym.make(ENV_ID, world="empty"), skip_render_check=True)  # through its wrappers


def test_the_env_is_rebuilt_from_its_spec() -> None:
    env = gym.make(ENV_ID, world="escape", lidar_beams=12, goal_range=3.0)
    for again in (gym.make(env.spec), env.spec.make()):
        assert again.spec == env.spec
        assert again.unwrapped.observation_spec == env.unwrapped.observation_spec
        a, _ = env.reset(seed=4)
        b, _ = again.reset(seed=4)
        np.testing.assert_array_equal(a, b)


def test_the_registered_limit_truncates_as_a_timeout() -> None:
    env = gym.make(ENV_ID, world="empty")
    assert env.spec.max_episode_steps == 500
    env.reset(seed=0, options={"start": {"x": 0, "y": 0, "yaw": 0}, "goal": {"x": 1, "y": 1}})
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.array([-1.0, 1.0], np.float32))
        steps += 1
    assert (steps, truncated, info["outcome"]) == (500, True, "timeout")


SPIN = np.array([-1.0, 1.0], np.float32)  # v = 0, full turn: spins in place, never ends itself
PLACES = {"start": {"x": 0, "y": 0, "yaw": 0}, "goal": {"x": 1, "y": 1}}
TimeLimit = gym.wrappers.TimeLimit


@pytest.mark.parametrize(
    "wrap",
    [
        lambda: TimeLimit(NavEnv("empty"), 7),  # around the bare env
        lambda: TimeLimit(gym.make(ENV_ID, world="empty"), 7),  # around make's wrappers
        lambda: gym.make(ENV_ID, world="empty", max_episode_steps=7),  # make's own TimeLimit
        lambda: TimeLimit(TimeLimit(NavEnv("empty"), 30), 7),  # the shorter of two
        lambda: TimeLimit(TimeoutOutcome(NavEnv("empty")), 7),  # around the project's wrapper
        lambda: TimeoutOutcome(TimeLimit(gym.make(ENV_ID, world="empty"), 7)),
        lambda: gym.wrappers.RecordEpisodeStatistics(TimeLimit(NavEnv("empty"), 7)),
    ],
    ids=["bare", "made", "make-limit", "nested", "outside-ours", "inside-ours", "under-stats"],
)
def test_a_users_own_time_limit_truncates_as_a_timeout(wrap) -> None:
    env = wrap()
    for episode in range(2):  # the wrapper's counter restarts with each reset
        env.reset(seed=episode, options=PLACES)
        steps = [env.step(SPIN) for _ in range(7)]
        assert [s[4]["outcome"] for s in steps] == [None] * 6 + ["timeout"]
        assert [s[3] for s in steps] == [False] * 6 + [True]
        assert not any(s[2] for s in steps)


def test_the_time_limit_must_be_the_caller() -> None:
    """A step that bypasses the TimeLimit (env.unwrapped.step) is not its truncation."""
    env = TimeLimit(NavEnv("empty"), 3)
    env.reset(seed=0, options=PLACES)
    env.step(SPIN)
    env.step(SPIN)  # the limit would truncate the next step taken through it
    _, _, _, truncated, info = env.unwrapped.step(SPIN)
    assert (truncated, info["outcome"]) == (False, None)
    assert env.step(SPIN)[4]["outcome"] == "timeout"


def test_reaching_the_goal_on_the_limits_last_step_is_a_goal() -> None:
    forward = np.array([1.0, 0.0], np.float32)
    places = {"start": {"x": 0, "y": 0, "yaw": 0}, "goal": {"x": 1, "y": 0}}
    env = NavEnv("empty")
    env.reset(seed=0, options=places)
    steps = 1
    while not env.step(forward)[2]:
        steps += 1
    limited = TimeLimit(NavEnv("empty"), steps)
    limited.reset(seed=0, options=places)
    for _ in range(steps - 1):
        assert limited.step(forward)[4]["outcome"] is None
    _, _, terminated, truncated, info = limited.step(forward)
    assert (terminated, truncated, info["outcome"]) == (True, True, "goal")


def test_a_users_time_limit_wrapped_around_timeout_outcome_re_makes_from_its_spec() -> None:
    env = TimeoutOutcome(TimeLimit(gym.make(ENV_ID, world="empty"), 7))
    assert gym.make(env.spec).spec == env.spec  # the wrapper records its arguments


@pytest.mark.parametrize(
    "kwargs",
    [
        {"vectorization_mode": "sync", "max_episode_steps": 7},  # make's TimeLimit in each env
        {"vectorization_mode": "sync", "wrappers": [lambda e: TimeLimit(e, 7)]},
        {"vectorization_mode": "vector_entry_point", "max_episode_steps": 7},  # NavVecEnv's own
    ],
    ids=["sync-make-limit", "sync-own-limit", "batched"],
)
def test_make_vec_truncations_are_timeouts(kwargs) -> None:
    venv = gym.make_vec(ENV_ID, num_envs=2, world="empty", **kwargs)
    venv.reset(seed=0, options=PLACES)
    for _ in range(6):
        _, _, _, truncated, infos = venv.step(np.stack([SPIN, SPIN]))
        assert not truncated.any()
    _, _, terminated, truncated, infos = venv.step(np.stack([SPIN, SPIN]))
    assert truncated.all() and not terminated.any()
    assert list(infos["outcome"]) == ["timeout", "timeout"]


def test_make_vec_returns_the_batched_env() -> None:
    venv = gym.make_vec(
        ENV_ID, num_envs=64, vectorization_mode="vector_entry_point", world="cluttered"
    )
    assert isinstance(venv.unwrapped, NavVecEnv) and venv.num_envs == 64
    assert venv.unwrapped.sim.params[P_MAXSTEPS] == 500  # the registered episode limit
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (64, 41)
    single, _ = NavEnv("cluttered").reset(seed=3)
    np.testing.assert_array_equal(obs[3], single)
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", world="cluttered")
    np.testing.assert_array_equal(sync.reset(seed=0)[0], obs[:2])


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf]])
def test_non_finite_actions_are_refused(bad) -> None:
    env = NavEnv("empty")
    env.reset(seed=0)
    pose = env.pose
    with pytest.raises(ValueError, match=r"action: must be finite, got \["):
        env.step(np.array(bad, np.float32))
    assert env.pose == pose
    venv = NavVecEnv(3, "empty")
    venv.reset(seed=0)
    actions = np.zeros((3, 2), np.float32)
    actions[1] = bad
    with pytest.raises(ValueError, match="action: must be finite"):
        venv.step(actions)
    with pytest.raises(ValueError, match=r"action: expected 6 numbers, got shape \(2,\)"):
        venv.step(np.zeros(2))


@pytest.mark.parametrize(
    ("given", "mode"),
    [
        ("next_step", AutoresetMode.NEXT_STEP),
        ("NEXT_STEP", AutoresetMode.NEXT_STEP),
        ("NextStep", AutoresetMode.NEXT_STEP),
        ("same_step", AutoresetMode.SAME_STEP),
        ("sameStep", AutoresetMode.SAME_STEP),
        ("Same_Step", AutoresetMode.SAME_STEP),
        ("SameStep", AutoresetMode.SAME_STEP),
        ("disabled", AutoresetMode.DISABLED),
        (AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP),
    ],
)
def test_autoreset_mode_accepts_values_and_names_in_any_case(given, mode) -> None:
    assert NavVecEnv(1, "empty", autoreset_mode=given).autoreset_mode is mode


@pytest.mark.parametrize("given", ["same_step", "Same_Step", AutoresetMode.SAME_STEP])
def test_make_vec_passes_the_autoreset_mode_on(given) -> None:
    venv = gym.make_vec(
        ENV_ID,
        num_envs=2,
        vectorization_mode="vector_entry_point",
        autoreset_mode=given,
        max_episode_steps=3,
    )
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    venv.reset(seed=0, options=PLACES)
    for _ in range(3):
        _, _, _, truncated, infos = venv.step(np.stack([SPIN, SPIN]))
    assert truncated.all() and list(infos["outcome"]) == ["timeout"] * 2
    assert "final_obs" in infos  # SAME_STEP: the episode's end and the next start at once


def test_an_unknown_autoreset_mode_lists_the_allowed() -> None:
    with pytest.raises(ValueError, match="autoreset_mode: must be an AutoresetMode or one of"):
        NavVecEnv(1, "empty", autoreset_mode="sometimes")


def test_rgb_array_frames_show_the_episode() -> None:
    env = NavEnv("moving", render_mode="rgb_array")
    assert env.metadata["render_fps"] == pytest.approx(10.0)
    assert NavEnv("empty", dt=0.05).metadata["render_fps"] == pytest.approx(20.0)
    assert NavEnv.metadata["render_fps"] == 10  # the class's stays untouched
    env.reset(seed=2)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert max(first.shape[:2]) == 480 and first.shape[0] % 2 == first.shape[1] % 2 == 0
    for _ in range(15):
        env.step(np.array([1.0, 0.4], np.float32))
    later = env.render()
    assert later.shape == first.shape and (later != first).any()  # robot, path, movers moved
    path_blue = np.all(later == np.array(lab.sim.render.PATH, np.uint8), axis=2)
    assert path_blue.sum() > 20 and not np.all(first == lab.sim.render.PATH, axis=2).any()
    assert NavEnv("empty").render() is None
    with pytest.raises(ValueError, match="render_mode: must be None or one of"):
        NavEnv("empty", render_mode="human")
    venv = NavVecEnv(2, "cluttered", render_mode="rgb_array")
    venv.reset(seed=2)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == first.shape


def test_rendering_costs_little_next_to_a_training_step() -> None:
    """A frame against one SAC env step with its update (the lab's default network and batch,
    one env), both medians on this machine."""
    from lab.algos import make_agent

    torch.set_num_threads(1)
    env = NavEnv("cluttered", render_mode="rgb_array")
    env.reset(seed=0)
    renders = []
    for _ in range(30):
        env.step(np.array([0.5, 0.2], np.float32))
        t = time.perf_counter()
        env.render()
        renders.append(time.perf_counter() - t)
    venv = NavVecEnv(1, "cluttered", shortest_path=False)
    agent = make_agent("sac", venv.single_observation_space, venv.single_action_space)
    steps = []
    agent.learn(venv, agent.cfg.learning_starts + agent.cfg.batch_size)  # fill the buffer
    for _ in range(30):
        t = time.perf_counter()
        agent.learn(venv, agent.num_steps + 1)
        steps.append(time.perf_counter() - t)
    render_s, step_s = float(np.median(renders)), float(np.median(steps))
    assert render_s < 0.5 * step_s, (render_s, step_s)


def test_record_video_writes_an_episode(tmp_path) -> None:
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (the dev extra has it)")
    env = gym.wrappers.RecordVideo(
        gym.make(ENV_ID, world="cluttered", render_mode="rgb_array", max_episode_steps=20),
        str(tmp_path),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
