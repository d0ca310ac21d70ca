"""A tiny run end to end: every file, consistent step columns, best.pt, early stop, PPO."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from lab.server import (
    TrainHooks,
    TrainingDiverged,
    create_run,
    load_checkpoint,
    load_policy,
    train_config,
    train_run,
)
from lab.server.recorder import Recorder


def _check_steps(run, total: int, num_envs: int, cfg) -> None:
    ep, ev, tr = run.episodes(), run.evals(), run.train_log()
    assert len(ep) > 0 and ep["step"].is_monotonic_increasing
    assert ep["step"].max() <= total and (ep["step"] % num_envs == 0).all()
    assert not ep.duplicated(["step", "env"]).any()
    assert set(ep["outcome"]) <= {"goal", "collision", "timeout"}
    assert (ep["length"] <= cfg.env.max_episode_steps).all()
    eval_steps = list(range(cfg.train.eval_every, total + 1, cfg.train.eval_every))
    assert ev["step"].tolist() == eval_steps
    rates = ev[["success_rate", "collision_rate", "timeout_rate"]].sum(axis=1)
    assert np.allclose(rates, 1.0)
    assert tr["step"].tolist() == list(range(cfg.train.log_every, total + 1, cfg.train.log_every))
    assert (tr["steps_per_s"] > 0).all() and "critic_loss" in tr.columns
    ckpt_steps = [s for s, _ in run.checkpoints()]
    assert ckpt_steps == list(
        range(cfg.train.checkpoint_every, total + 1, cfg.train.checkpoint_every)
    )


def test_tiny_run_writes_every_file_with_consistent_steps(tmp_path, tiny_config):
    seen: list = []
    result = train_config(tiny_config, runs_dir=tmp_path, hooks=TrainHooks(on_progress=seen.append))
    run = result.run
    assert (result.status, result.reason, result.step) == ("finished", "done", 800)
    for name in (
        "config.toml",
        "meta.json",
        "status.json",
        "episodes.csv",
        "evals.csv",
        "train.csv",
    ):
        assert (run.path / name).is_file(), name
    _check_steps(run, 800, 4, tiny_config)
    assert run.status()["status"] == "finished"
    assert seen[-1].status == "finished" and seen[-1].step == 800
    assert seen[-1].last_eval == result.last_eval and result.last_eval["step"] == 800
    ckpt = load_checkpoint(run.latest_checkpoint())
    assert ckpt["step"] == 800 and ckpt["config"] == tiny_config.resolved().to_dict()
    policy = load_policy(run.latest_checkpoint())
    obs = torch.zeros(3, 41)
    assert policy(obs).shape == (3, 2)
    stochastic = load_policy(run.latest_checkpoint(), deterministic=False)
    assert stochastic.act(np.zeros(41, np.float32)).shape == (2,)
    with pytest.raises(ValueError, match="already has progress"):
        train_run(run)


def test_best_checkpoint_tracks_the_best_evaluation(tmp_path, tiny_config):
    cfg = tiny_config.with_overrides({"train.eval_every": 200, "train.checkpoint_every": 400})
    run = train_config(cfg, runs_dir=tmp_path).run
    ev = run.evals()
    order = ev.sort_values(["success_rate", "mean_return"], ascending=False, kind="stable")
    best_step = int(order.iloc[0]["step"])
    best = load_checkpoint(run.best_checkpoint())
    assert best["step"] == best_step
    assert best["best"]["mean_return"] == pytest.approx(order.iloc[0]["mean_return"])
    assert (run.checkpoint_dir / f"step_{best_step}.pt").is_file()  # best is a kept step


def test_best_is_the_highest_success_rate_then_the_highest_return(
    tmp_path, tiny_config, monkeypatch
):
    """Crafted evaluations (the tiny run never succeeds): a higher success rate wins over a
    higher return, a higher return breaks a success tie, an equal one keeps the earlier best.
    best.pt (the trainer's rule) and Run.best_eval (read from evals.csv) must agree."""
    from types import SimpleNamespace

    from lab.server import training

    # (success_rate, mean_return) of the evaluation at step 100·i, and the best step after it.
    script = [((0.0, -50.0), 100), ((0.0, -10.0), 200), ((0.5, -80.0), 300),
              ((0.5, -90.0), 300), ((0.25, 100.0), 300), ((0.5, -80.0), 300),
              ((0.5, -70.0), 700), ((1.0, -200.0), 800)]  # fmt: skip
    rows = iter(script)

    def crafted(*_args, **_kwargs):
        (success, ret), _ = next(rows)
        return SimpleNamespace(to_row=lambda step: {
            "step": step, "episodes": 4, "success_rate": success, "collision_rate": 1 - success,
            "timeout_rate": 0.0, "spl": success, "mean_return": ret,
            "mean_time_to_goal_s": None, "spins": 0})  # fmt: skip

    monkeypatch.setattr(training, "evaluate", crafted)
    trainer = training._Trainer(create_run(tiny_config, runs_dir=tmp_path), TrainHooks())
    trainer.setup(resume=False)
    for i, (_, best_step) in enumerate(script, start=1):
        trainer.evaluate(100 * i)
        assert load_checkpoint(trainer.run.best_checkpoint())["step"] == best_step, i
        assert trainer.run.best_eval()["step"] == best_step, i
    assert trainer.best["success_rate"] == 1.0 and trainer.best["mean_return"] == -200.0
    trainer.envs.close()


def test_on_eval_returning_false_stops_early_with_a_checkpoint(tmp_path, tiny_config):
    calls: list[int] = []

    def on_eval(step: int, metrics: dict) -> bool:
        calls.append(step)
        assert set(metrics) >= {"success_rate", "spl", "mean_return", "spins"}
        return False

    result = train_config(tiny_config, runs_dir=tmp_path, hooks=TrainHooks(on_eval=on_eval))
    assert (result.status, result.reason, result.step) == ("stopped", "on_eval", 400)
    assert calls == [400]
    assert [s for s, _ in result.run.checkpoints()] == [200, 400]
    assert result.run.status()["status"] == "stopped"


def test_ppo_run_end_to_end(tmp_path, tiny_dict):
    tiny_dict["algo"] = {"name": "ppo", "hidden": [16, 16], "n_steps": 48, "batch_size": 64,
                         "n_epochs": 1}  # fmt: skip
    tiny_dict["train"].update(total_steps=400, checkpoint_every=100, eval_every=200)
    from lab.server import ExperimentConfig

    result = train_config(ExperimentConfig.from_dict(tiny_dict), runs_dir=tmp_path)
    assert result.step == 400
    assert [s for s, _ in result.run.checkpoints()] == [100, 200, 300, 400]
    assert result.run.evals()["step"].tolist() == [200, 400]
    assert result.run.train_log()["step"].tolist() == [100, 200, 300, 400]


def test_checkpoints_and_evaluations_wait_for_a_checkpointable_step(tmp_path, tiny_config):
    from lab.algos import LoopStep
    from lab.server.training import _Trainer

    trainer = _Trainer(create_run(tiny_config, runs_dir=tmp_path), TrainHooks())
    trainer.setup(resume=False)
    zeros, no = np.zeros(4), np.zeros(4, bool)

    def step(n: int, ok: bool) -> LoopStep:
        arrays = {"obs": zeros, "actions": zeros, "rewards": zeros}
        flags = {"terminated": no, "truncated": no, "valid": ~no}
        return LoopStep(n, **arrays, **flags, infos={}, metrics={}, checkpointable=ok)

    trainer(step(400, False))
    assert trainer.run.checkpoints() == [] and trainer.run.evals().empty
    trainer(step(404, True))
    assert [s for s, _ in trainer.run.checkpoints()] == [404]
    assert trainer.run.evals()["step"].tolist() == [404]
    assert (trainer.next_eval, trainer.next_ckpt) == (800, 600)
    trainer.envs.close()


def test_nan_loss_raises_training_diverged(tmp_path):
    rec = Recorder(tmp_path, num_envs=1, log_every=10, step=0, next_log=10)
    rec.add_metrics(5, {"loss": 1.0})
    with pytest.raises(TrainingDiverged, match="diverged at step 6: loss = nan") as err:
        rec.add_metrics(6, {"loss": float("nan")})
    assert (err.value.step, err.value.metric) == (6, "loss")


def test_episode_rows_skip_autoreset_steps(tmp_path):
    rec = Recorder(tmp_path, num_envs=2, log_every=10, step=0, next_log=10)
    f, t = np.array([False, False]), np.array([True, False])
    live, env0_resets = np.array([True, True]), np.array([False, True])
    rec.record(2, np.array([1.0, 2.0]), f, f, live, {})
    outcomes = np.array(["goal", None], dtype=object)
    rec.record(4, np.array([3.0, 1.0]), t, f, live, {"outcome": outcomes, "_outcome": t})
    rec.record(6, np.array([0.0, 1.0]), f, np.array([False, True]), env0_resets, {})
    rec.flush()
    rows = pd.read_csv(tmp_path / "episodes.csv").to_dict("records")
    assert rows == [
        {"step": 4, "env": 0, "return": 4.0, "length": 2, "outcome": "goal"},
        {"step": 6, "env": 1, "return": 4.0, "length": 3, "outcome": "timeout"},
    ]
    assert rec.mean_return() == 4.0 and rec.success_rate() == 0.5


def test_create_run_then_train_run_by_path(tmp_path, tiny_config):
    run = create_run(tiny_config.with_overrides({"train.total_steps": 200}), runs_dir=tmp_path)
    assert train_run(str(run.path)).step == 200
