"""Stable-Baselines3 on the env: its make_vec_env on the registered id, the batched adapter
(step for step equal to SB3's DummyVecEnv of NavEnvs), PPO training and video recording."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecVideoRecorder

from lab.sb3 import NavSB3VecEnv
from lab.sim import ENV_ID, NavEnv, NavVecEnv

KW = {"world": "cluttered", "max_episode_steps": 25, "lidar_beams": 12}


def test_make_vec_env_on_the_registered_id() -> None:
    venv = make_vec_env(ENV_ID, n_envs=8, seed=0, env_kwargs={"world": "cluttered"})
    obs = venv.reset()
    assert obs.shape == (8, 41)
    obs, rewards, _, infos = venv.step(np.zeros((8, 2), np.float32))
    assert rewards.shape == (8,) and len(infos) == 8 and np.isfinite(obs).all()
    assert venv.get_attr("metadata", [0])[0]["render_fps"] == 10.0


def test_the_adapter_steps_like_dummy_vec_env() -> None:
    ours = NavSB3VecEnv(num_envs=3, **KW)
    theirs = DummyVecEnv([lambda: NavEnv(**KW) for _ in range(3)])
    ours.seed(7)
    theirs.seed(7)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(80):
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        a, b = ours.step(actions), theirs.step(actions)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_allclose(a[1], b[1], rtol=1e-6)
        np.testing.assert_array_equal(a[2], b[2])
        for mine, ref in zip(a[3], b[3], strict=True):
            assert mine["outcome"] == ref["outcome"]
            if "terminal_observation" in ref:
                ends += 1
                np.testing.assert_array_equal(
                    mine["terminal_observation"], ref["terminal_observation"]
                )
                assert mine["TimeLimit.truncated"] == ref["TimeLimit.truncated"]
                assert mine["is_success"] == (ref["outcome"] == "goal")
            else:
                assert "terminal_observation" not in mine
    assert ends >= 6  # every env ended some episodes (timeouts at 25 steps at the latest)


def test_the_adapter_needs_same_step_autoreset() -> None:
    with pytest.raises(ValueError, match="venv: needs autoreset_mode SameStep"):
        NavSB3VecEnv(NavVecEnv(2, "empty"))
    with pytest.raises(ValueError, match="world: give either venv"):
        NavSB3VecEnv(NavVecEnv(2, "empty", autoreset_mode="same_step"), world="empty")


def test_ppo_trains_on_the_batched_adapter() -> None:
    torch.set_num_threads(1)
    venv = VecMonitor(NavSB3VecEnv(num_envs=16, world="empty", max_episode_steps=50, seed=0))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=256,
        n_epochs=2,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=4096)
    assert model.num_timesteps == 4096
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw episodes end through the adapter
    lengths = [ep["l"] for ep in model.ep_info_buffer]
    assert max(lengths) <= 50
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (16, 2) and np.isfinite(actions).all()


def test_vec_video_recorder_on_both(tmp_path) -> None:
    pytest.importorskip("moviepy", reason="VecVideoRecorder needs moviepy (the dev extra has it)")
    for name, venv in (
        ("batched", NavSB3VecEnv(num_envs=2, render_mode="rgb_array", **KW)),
        ("dummy", make_vec_env(ENV_ID, n_envs=2, env_kwargs={**KW, "render_mode": "rgb_array"})),
    ):
        rec = VecVideoRecorder(
            venv, str(tmp_path), lambda step: step == 0, video_length=15, name_prefix=name
        )
        rec.reset()
        for _ in range(16):
            rec.step(np.zeros((2, 2), np.float32))
        rec.close()
        videos = list(tmp_path.glob(f"{name}*.mp4"))
        assert len(videos) == 1 and videos[0].stat().st_size > 1000, name
