"""Checkpoints record their observation spec; older ones keep the spec they were trained with."""

from __future__ import annotations

import math

import pytest
import torch

from lab.server import (
    ConfigError,
    ExperimentConfig,
    Run,
    checkpoint_config,
    checkpoint_observation,
    create_run,
    load_checkpoint,
    load_policy,
    train_config,
)
from lab.server.checkpoint import save_checkpoint


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    cfg = ExperimentConfig.from_dict(
        {
            "world": {"preset": "cluttered"},
            "env": {"max_episode_steps": 30, "goal_range": 4.0},
            "algo": {"name": "sac", "hidden": [8], "learning_starts": 50, "batch_size": 16},
            "train": {
                "total_steps": 100,
                "num_envs": 2,
                "checkpoint_every": 100,
                "eval_every": 100,
                "eval_episodes": 1,
                "log_every": 50,
            },
        }
    )
    result = train_config(cfg, runs_dir=tmp_path_factory.mktemp("runs"))
    return cfg, result.run.latest_checkpoint()


def test_every_checkpoint_records_the_spec(trained) -> None:
    cfg, path = trained
    state = load_checkpoint(path)
    assert state["observation"]["version"] == 2 and state["observation"]["goal_range"] == 4.0
    spec = checkpoint_observation(path)
    assert spec == cfg.observation_spec() == cfg.make_eval_env().observation_spec
    assert checkpoint_config(path).env.obs_version == 2


def _legacy(state: dict) -> dict:
    """The checkpoint as the lab wrote it before observation specs existed."""
    old = {k: v for k, v in state.items() if k != "observation"}
    env = {k: v for k, v in old["config"]["env"].items() if k not in ("obs_version", "goal_range")}
    return {**old, "config": {**old["config"], "env": env}}


def test_a_checkpoint_without_a_spec_is_version_1(trained, tmp_path) -> None:
    _, path = trained
    old = tmp_path / "old.pt"
    state = load_checkpoint(path)
    save_checkpoint(old, {k: v for k, v in _legacy(state).items() if k != "format"})
    cfg = checkpoint_config(old)
    assert cfg.env.obs_version == 1
    spec = checkpoint_observation(old)
    assert spec.version == 1 and spec.goal_range is None
    assert spec.arena_diagonal == pytest.approx(math.hypot(3.7, 3.85))
    env = cfg.make_eval_env()
    obs, info = env.reset(seed=0)
    assert obs[36] == pytest.approx(info["distance_to_goal"] / math.hypot(3.7, 3.85), rel=1e-6)
    # the rebuilt agent (stochastic playback) reads the same legacy config
    action = load_policy(old, deterministic=False).act(obs)
    assert action.shape == (2,) and torch.isfinite(torch.as_tensor(action)).all()


def test_an_old_run_folder_keeps_version_1(tmp_path) -> None:
    run = create_run(ExperimentConfig(), runs_dir=tmp_path)
    toml = run.path / "config.toml"
    text = toml.read_text()
    assert "obs_version = 2" in text
    toml.write_text("\n".join(line for line in text.splitlines() if "obs_version" not in line))
    assert Run(run.path).config.env.obs_version == 1
    assert ExperimentConfig.from_toml(toml).env.obs_version == 2  # a user's file: the default


def test_bad_observation_settings_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"env\.obs_version: must be less than or equal to 2"):
        ExperimentConfig.from_dict({"env": {"obs_version": 3}})
    with pytest.raises(ConfigError, match=r"env\.goal_range: must be greater than 0"):
        ExperimentConfig.from_dict({"env": {"goal_range": 0}})
    with pytest.raises(ConfigError, match=r"env\.obs_version: applies to the navigation env"):
        ExperimentConfig.from_dict({"env": {"id": "Pendulum-v1", "obs_version": 2}})
