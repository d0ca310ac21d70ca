"""Batched seeds in the engine: S run folders as if trained alone, each resumable alone."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
import torch

from lab.algos.ppo_seeds import PPOSeedGroup
from lab.algos.seed_group import SeedGroup
from lab.cli import main
from lab.server import (
    ConfigError,
    ExperimentConfig,
    Run,
    TrainHooks,
    create_runs,
    load_checkpoint,
    train_batched,
    train_run,
)
from tests.server.conftest import TINY

TOTAL = 400
# PPO: a rollout of 25 steps x 4 envs, an update every 100 steps, early stops on the KL
PPO = {"name": "ppo", "hidden": [16, 16], "n_steps": 25, "batch_size": 32, "n_epochs": 3,
       "target_kl": 0.005}  # fmt: skip
ALGOS = ["sac", "ppo"]


def config(algo: str = "sac", **train) -> ExperimentConfig:
    data = json.loads(json.dumps(TINY))
    if algo == "ppo":  # episodes of at most 20 steps: enough of them, time-limit bootstraps
        data["algo"], data["env"]["max_episode_steps"] = dict(PPO), 20
    data["train"].update({"total_steps": TOTAL, "checkpoint_every": 200, "eval_every": 200,
                          **train})  # fmt: skip
    return ExperimentConfig.from_dict(data)


def episodes(run: Run) -> pd.DataFrame:
    return run.episodes()[["step", "return", "outcome", "length"]].reset_index(drop=True)


def assert_same_episodes(a: Run, b: Run, exact: bool = False) -> None:
    ea, eb = episodes(a), episodes(b)
    assert len(ea) >= 3
    pd.testing.assert_frame_equal(ea.drop(columns="return"), eb.drop(columns="return"))
    tol = 0 if exact else 1e-3
    assert (ea["return"] - eb["return"]).abs().max() <= tol


def final_actor(run: Run) -> dict[str, torch.Tensor]:
    """The policy's weights in the run's last checkpoint (PPO's: its actor-critic model)."""
    step = run.checkpoints()[-1][0]
    parts = load_checkpoint(run.checkpoint_dir / f"step_{step}.pt")["agent"]["components"]
    return parts["model"] if run.config.algo.name == "ppo" else parts["actor"]


@pytest.mark.parametrize("algo", ALGOS)
def test_batched_seeds_write_the_runs_they_would_alone(tmp_path, algo):
    """Each seed of a batched group: the same episodes, evaluations, checkpoint steps and
    (to rounding) final weights as the same seed trained alone."""
    cfg = config(algo)
    batched = create_runs(cfg, seeds=2, name="b", runs_dir=tmp_path)
    results = train_batched(batched)
    assert [r.status for r in results] == ["finished", "finished"]
    for run in create_runs(cfg, seeds=2, name="u", runs_dir=tmp_path):
        train_run(run)
    for k in range(2):
        b, u = batched[k], Run(tmp_path / f"u-s{k}")
        assert b.status()["status"] == "finished" and b.status()["step"] == TOTAL
        assert_same_episodes(b, u)
        assert [s for s, _ in b.checkpoints()] == [s for s, _ in u.checkpoints()] == [200, 400]
        assert list(b.evals()["step"]) == list(u.evals()["step"])
        for key, value in final_actor(u).items():
            torch.testing.assert_close(final_actor(b)[key], value, atol=1e-4, rtol=0)
    # the two seeds are different runs
    assert not episodes(batched[0]).equals(episodes(batched[1]))


@pytest.mark.parametrize("algo", ALGOS)
def test_one_seed_of_a_batched_group_resumes_alone(tmp_path, algo):
    """Stopped at step 200, a group resumed batched and one of its seeds resumed alone (plain
    `train_run`) continue the same way."""
    runs = create_runs(config(algo), seeds=3, name="g", runs_dir=tmp_path)
    hooks = TrainHooks(on_eval=lambda step, row: step < 200)
    train_batched(runs, hooks=hooks)
    assert {r.status()["status"] for r in runs} == {"stopped"}
    alone = Run(shutil.copytree(runs[1].path, tmp_path / "alone" / runs[1].id))
    train_batched(runs, resume=True)
    train_run(alone, resume=True)
    assert runs[1].status()["status"] == alone.status()["status"] == "finished"
    assert_same_episodes(runs[1], alone)
    for key, value in final_actor(alone).items():
        torch.testing.assert_close(final_actor(runs[1])[key], value, atol=1e-4, rtol=0)


@pytest.mark.parametrize("algo", ALGOS)
def test_a_diverging_seed_fails_alone(tmp_path, monkeypatch, algo):
    """A NaN loss in seed 1 marks its run diverged with the metric and step; seeds 0 and 2
    finish with exactly the episodes they have in a healthy group."""
    healthy = create_runs(config(algo), seeds=3, name="h", runs_dir=tmp_path)
    train_batched(healthy)
    if algo == "ppo":  # seed 1's returns in the update at step 300
        rows = PPOSeedGroup._rollout_rows

        def poisoned_rows(self, live, last_value):
            data, n = rows(self, live, last_value)
            if self.members[1].num_steps >= 300:
                data[-1][1] = float("nan")
            return data, n

        monkeypatch.setattr(PPOSeedGroup, "_rollout_rows", poisoned_rows)
    else:  # seed 1's rewards in its minibatches from step 300
        batch = SeedGroup._batch

        def poisoned(self, k):
            b = batch(self, k)
            if k == 1 and self.members[1].num_steps >= 300:
                b.rewards[:] = float("nan")
            return b

        monkeypatch.setattr(SeedGroup, "_batch", poisoned)
    runs = create_runs(config(algo), seeds=3, name="p", runs_dir=tmp_path)
    results = train_batched(runs)
    assert results[1] is None and results[0].status == results[2].status == "finished"
    status = runs[1].status()
    assert status["status"] == "diverged"
    assert "training diverged at step 300" in status["error"] and "nan" in status["error"]
    assert [s for s, _ in runs[1].checkpoints()] == [200]  # the last good one
    for k in (0, 2):
        assert_same_episodes(runs[k], healthy[k], exact=True)


def test_cli_batched_seeds_and_resume(tmp_path, monkeypatch, capsys):
    """`lab train --seeds 2 --batched` records train.batched_seeds, writes both folders and a
    checkpoint `lab eval` reads; `lab train --resume` of the group batches it again."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "exp.toml").write_text(config(total_steps=200).to_toml())
    assert main(["train", "exp.toml", "--seeds", "2", "--batched", "--name", "exp"]) == 0
    out = capsys.readouterr().out
    assert "exp-s0: finished at step 200" in out and "exp-s1: finished at step 200" in out
    for k in range(2):
        assert Run(tmp_path / "runs" / f"exp-s{k}").config.train.batched_seeds
    assert main(["eval", "--policy", "exp-s1", "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    calls = []
    monkeypatch.setattr("lab.server.console.train_batched",
                        lambda runs, resume, hooks: calls.append((len(runs), resume)))  # fmt: skip
    assert main(["train", "--resume", "exp"]) == 0
    assert calls == [(2, True)]


def test_batched_seeds_refuse_what_does_not_batch(tmp_path, capsys, monkeypatch):
    data = json.loads(json.dumps(TINY))
    data["algo"] = dict(PPO)
    data["train"]["batched_seeds"] = True
    assert ExperimentConfig.from_dict(data).train.batched_seeds  # every shipped algorithm batches
    # an algorithm without a batched group (as one registered in ALGORITHMS could be)
    monkeypatch.setattr("lab.server.config.BATCHED_ALGORITHMS", ("ddpg", "sac", "td3"))
    with pytest.raises(ConfigError, match=r"train\.batched_seeds: batches ddpg, sac, td3 only"):
        ExperimentConfig.from_dict(data)
    cfg = config()
    runs = create_runs(cfg, seeds=1, name="a", runs_dir=tmp_path)
    runs += create_runs(cfg.with_overrides({"train.seed": 1, "algo.learning_rate": 1e-3}),
                        name="b", runs_dir=tmp_path)  # fmt: skip
    with pytest.raises(ValueError, match="runs: batched seeds need one config"):
        train_batched(runs)
    (tmp_path / "exp.toml").write_text(cfg.to_toml())
    args = ["train", str(tmp_path / "exp.toml"), "--seeds", "2", "--batched", "--jobs", "2"]
    assert main([*args, "--runs-dir", str(tmp_path / "r")]) == 2
    assert "--jobs: batched seeds train in one process" in capsys.readouterr().err


def test_batched_seeds_that_do_not_fit_in_memory_are_refused_before_any_folder(tmp_path, capsys):
    from lab.server.trainable import check_group_memory, memory_need

    cfg = config()
    one = sum(memory_need(cfg).values())
    check_group_memory(cfg, 3, available=3 * one)
    with pytest.raises(ValueError, match=r"seeds: 4 batched seeds would need .* GiB together"):
        check_group_memory(cfg, 4, available=3 * one)
    huge = cfg.with_overrides({"algo.buffer_size": 10**7})  # 3.2 GiB a seed: 64 need 205 GiB
    (tmp_path / "exp.toml").write_text(huge.to_toml())
    runs_dir = tmp_path / "runs"
    args = ["train", str(tmp_path / "exp.toml"), "--seeds", "64", "--batched"]
    assert main([*args, "--runs-dir", str(runs_dir)]) == 2
    assert "--seeds: 64 batched seeds would need" in capsys.readouterr().err
    assert not runs_dir.exists()


@pytest.mark.parametrize("batched", [False, True])
def test_runs_train_at_their_thread_count_and_give_it_back(tmp_path, batched):
    """train.threads is torch's thread count while a run (or a batched group) trains, and the
    process's own afterwards."""
    seen: list[int] = []
    hooks = TrainHooks(on_progress=lambda p: seen.append(torch.get_num_threads()))
    runs = create_runs(config(total_steps=200, threads=2), seeds=2 if batched else 1,
                       runs_dir=tmp_path)  # fmt: skip
    if batched:
        train_batched(runs, hooks=hooks)
    else:
        train_run(runs[0], hooks=hooks)
    assert seen and set(seen) == {2}
    assert torch.get_num_threads() == 1
