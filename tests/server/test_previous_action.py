"""`env.previous_action = false`: trained, stored, and rebuilt wherever a checkpoint is used."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from lab.cli import main
from lab.server import (
    ConfigError,
    ExperimentConfig,
    checkpoint_config,
    evaluate,
    find_runs,
    load_policy,
)
from lab.server.checkpoint import build_agent
from lab.server.render import render_episodes
from lab.sim import NavEnv
from tests.server.conftest import TINY

BEAMS = 36


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run trained through `lab train --set env.previous_action=false` (a few hundred steps)."""
    root = tmp_path_factory.mktemp("prev")
    data = copy.deepcopy(TINY)
    data["train"].update(total_steps=300, checkpoint_every=150, eval_every=150)
    (root / "tiny.toml").write_text(ExperimentConfig.from_dict(data).to_toml())
    runs = str(root / "runs")
    argv = ["train", str(root / "tiny.toml"), "--runs-dir", runs]
    assert main([*argv, "--set", "env.previous_action=false"]) == 0
    (run,) = find_runs("tiny", runs)
    assert run.config.env.previous_action is False
    assert "previous_action = false" in (run.path / "config.toml").read_text()
    return run.best_checkpoint()


def test_the_checkpoint_rebuilds_the_short_observation(checkpoint: Path) -> None:
    cfg = checkpoint_config(checkpoint)
    assert cfg.env.previous_action is False
    assert cfg.env_kwargs()["previous_action"] is False
    policy = load_policy(checkpoint)
    assert tuple(policy.metadata["obs_shape"]) == (BEAMS + 3,)
    env = NavEnv(world="empty", **cfg.env_kwargs())
    obs, _ = env.reset(seed=0)
    assert obs.shape == (BEAMS + 3,) and policy.act(obs).shape == (2,)
    stochastic = load_policy(checkpoint, deterministic=False)  # the rebuilt agent
    assert stochastic.act(obs).shape == (2,)
    assert build_agent(cfg).act(obs[None], deterministic=True).shape == (1, 2)


def test_evaluate_eval_and_render_use_the_checkpoints_observation(
    checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    res = evaluate(
        load_policy(checkpoint), "empty", episodes=2, config=checkpoint_config(checkpoint)
    )
    assert res.to_dict()["episodes"] == 2
    assert main(["eval", "--policy", str(checkpoint), "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    done = render_episodes(checkpoint, tmp_path / "ep.gif", episodes=1, every=20, size_px=64)
    assert len(done) == 1


def test_a_default_config_keeps_the_previous_action() -> None:
    cfg = ExperimentConfig()
    assert cfg.env.previous_action is True
    env = NavEnv(world="empty", **cfg.env_kwargs())
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.array([0.5, -0.25], dtype=np.float32))
    assert obs.shape == (BEAMS + 5,) and tuple(obs[-2:]) == (0.5, -0.25)


@pytest.mark.parametrize("value", ["no", 1, 0.0, "false"])
def test_non_bool_values_name_the_key(value) -> None:
    with pytest.raises(ConfigError, match=r"^env\.previous_action: must be a valid boolean"):
        ExperimentConfig().with_overrides({"env.previous_action": value})
