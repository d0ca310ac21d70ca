"""Gymnasium-env mode: `[env] id = "Pendulum-v1"` configs, `lab train` / `--resume` / `eval` /
`runs` / `plot` on such a run, its evaluation (return and timeouts; no navigation metrics),
and the nav-only commands refusing it."""

from __future__ import annotations

import contextlib
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lab.cli import main
from lab.server import (
    ConfigError,
    ExperimentConfig,
    Run,
    TrainHooks,
    create_run,
    evaluate,
    load_checkpoint,
    load_policy,
    train_config,
    train_run,
)
from lab.server.evaluate import episode_seed
from lab.server.recorder import Recorder

PENDULUM = {
    "name": "pend",
    "env": {"id": "Pendulum-v1"},
    "algo": {"name": "sac", "hidden": [16, 16], "learning_starts": 100, "batch_size": 32},
    "train": {
        "total_steps": 600,
        "checkpoint_every": 200,
        "eval_every": 200,
        "eval_episodes": 3,
        "log_every": 100,
    },
}
JSON_KEYS = ["episodes", "success_rate", "collision_rate", "timeout_rate", "spl", "mean_return",
             "mean_time_to_goal_s"]  # fmt: skip


def pendulum(**train: int) -> ExperimentConfig:
    cfg = ExperimentConfig.from_dict(PENDULUM)
    return cfg.with_overrides({f"train.{k}": v for k, v in train.items()})


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Run, str]:
    """`lab train` on the tiny Pendulum experiment (module-scoped: trained once), and what it
    printed."""
    root = tmp_path_factory.mktemp("gym")
    (root / "pend.toml").write_text(pendulum().to_toml())
    runs = root / "runs"
    capture = root / "stdout.txt"
    with capture.open("w") as out, contextlib.redirect_stdout(out):
        assert main(["train", str(root / "pend.toml"), "--runs-dir", str(runs)]) == 0
    return root, Run(runs / "pend-s0"), capture.read_text()


# -- configs ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("env_id", "message"),
    [
        ("Pendulum-v9", "env.id: unknown Gymnasium env 'Pendulum-v9' (did you mean Pendulum-v1?"),
        ("NoSuchEnv-v0", "e.g. Pendulum-v1"),
        ("CartPole-v1", "env.id: 'CartPole-v1' has action space Discrete(2); the algorithms need"),
    ],
)
def test_an_env_id_must_be_registered_with_continuous_actions(env_id, message, tmp_path, capsys):
    (tmp_path / "bad.toml").write_text(f'[env]\nid = "{env_id}"\n')
    with pytest.raises(ConfigError, match=r"^env\.id: "):
        ExperimentConfig.from_dict({"env": {"id": env_id}})
    assert main(["train", str(tmp_path / "bad.toml"), "--runs-dir", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


@pytest.mark.parametrize(
    ("key", "table"),
    [
        ("world", {"world": {"preset": "empty"}}),
        ("robot", {"robot": {"preset": "burger"}}),
        ("lidar", {"lidar": {"beams": 24}}),
        ("reward", {"reward": {"preset": "sparse"}}),
        ("env.dt", {"env": {"dt": 0.1}}),
        ("env.goal_radius", {"env": {"goal_radius": 0.5}}),
        ("env.previous_action", {"env": {"previous_action": False}}),
        ("train.eval_worlds", {"train": {"eval_worlds": ["empty"]}}),
    ],
)
def test_navigation_settings_given_with_an_env_id_are_refused(key, table):
    """Even a value equal to the default: given explicitly, it would be silently ignored."""
    data = {**table, "env": {"id": "Pendulum-v1", **table.get("env", {})}}
    with pytest.raises(ConfigError) as err:
        ExperimentConfig.from_dict(data)
    assert str(err.value) == (
        f"{key}: applies to the navigation env only, not to env.id = 'Pendulum-v1' (remove it)"
    )


def test_the_env_keeps_its_own_time_limit_unless_the_experiment_sets_one():
    """Pendulum truncates at 200, not at the navigation default of 500."""
    cfg = ExperimentConfig.from_dict({"env": {"id": "Pendulum-v1"}})
    assert cfg.make_eval_env().spec.max_episode_steps == 200
    assert cfg.make_train_envs(2, seed=0).envs[0].spec.max_episode_steps == 200
    short = cfg.with_overrides({"env.max_episode_steps": 50})
    assert short.make_eval_env().spec.max_episode_steps == 50
    assert short.make_train_envs(2, seed=0).envs[1].spec.max_episode_steps == 50
    assert load_round_trip(short) == short and load_round_trip(cfg) == cfg
    assert "max_episode_steps" not in cfg.to_dict()["env"]


def load_round_trip(cfg: ExperimentConfig) -> ExperimentConfig:
    return ExperimentConfig.from_dict(ExperimentConfig.from_dict(cfg.to_dict()).to_dict())


def test_a_navigation_config_switches_to_a_gym_env_with_one_override():
    """Its tables were defaults, not given, so `--set env.id=...` does not trip over them."""
    nav = ExperimentConfig.from_dict({"train": {"total_steps": 20_000}})
    gym = nav.with_overrides({"env.id": "Pendulum-v1"})
    assert gym.is_gym and gym.train.total_steps == 20_000
    assert sorted(gym.to_dict()) == ["algo", "env", "train"]
    with pytest.raises(ConfigError, match=r"^world: applies to the navigation env only"):
        ExperimentConfig.from_dict({"world": {"preset": "empty"}}).with_overrides(
            {"env.id": "Pendulum-v1"}
        )


def test_the_shipped_pendulum_experiment_loads():
    cfg = ExperimentConfig.from_toml(
        Path(__file__).parents[2] / "experiments" / "baselines" / "pendulum_sac.toml"
    )
    assert (cfg.env.id, cfg.algo.name, cfg.train.total_steps) == ("Pendulum-v1", "sac", 20_000)
    assert (cfg.train.eval_every, cfg.train.eval_episodes) == (2000, 10)


# -- episodes and evaluation ------------------------------------------------------------------


def test_gym_episodes_without_an_outcome_are_terminated_or_timeout(tmp_path):
    """The navigation env's fallback label "collision" means nothing for a Gymnasium env."""
    gym = Recorder(tmp_path, num_envs=2, log_every=100, step=0, next_log=100, nav=False)
    nav_dir = tmp_path / "nav"
    nav_dir.mkdir()
    nav = Recorder(nav_dir, num_envs=2, log_every=100, step=0, next_log=100)
    valid = np.ones(2, bool)
    for rec in (gym, nav):
        rec.record(1, np.ones(2), np.array([True, False]), np.array([False, True]), valid, {})
        rec.flush()
    assert pd.read_csv(tmp_path / "episodes.csv")["outcome"].tolist() == ["terminated", "timeout"]
    assert pd.read_csv(nav_dir / "episodes.csv")["outcome"].tolist() == ["collision", "timeout"]
    assert gym.success_rate() is None and nav.success_rate() == 0.0


class Constant:
    """The same action everywhere (a stand-in policy: evaluation only needs `act`)."""

    def __init__(self, value: float) -> None:
        self.value = value

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.full((len(obs), 1), self.value, dtype=np.float32)


def rollout_return(env_id: str, seed: int, action: float) -> float:
    import gymnasium

    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, _ = env.step(np.array([action], dtype=np.float32))
        total, done = total + float(reward), terminated or truncated
    return total


@pytest.mark.parametrize("num_envs", [1, 2, 5])
def test_gym_evaluation_episode_i_is_reset_with_episode_seed_i(num_envs):
    """Whatever the pool size: the same returns as single rollouts from those seeds, and only
    return and timeouts are measured (Pendulum truncates every episode)."""
    cfg = ExperimentConfig.from_dict({"env": {"id": "Pendulum-v1"}})
    res = evaluate(Constant(0.0), episodes=5, seed=3, config=cfg, num_envs=num_envs)
    seeds = [episode_seed(3, i) for i in range(5)]
    assert [r.seed for r in res.records] == seeds
    expected = [rollout_return("Pendulum-v1", s, 0.0) for s in seeds]
    assert [r.ret for r in res.records] == pytest.approx(expected, rel=1e-9)
    assert len(set(expected)) == 5
    assert res.mean_return == pytest.approx(np.mean(expected))
    assert {r.outcome for r in res.records} == {"timeout"} and res.timeout_rate == 1.0
    assert all(math.isnan(v) for v in (res.success_rate, res.collision_rate, res.spl))
    assert res.mean_time_to_goal_s is None and res.spins is None


def test_gym_evaluation_tells_terminated_from_truncated_episodes():
    """Full force topples InvertedPendulum's pole in a few steps (terminated); a 2-step time
    limit cuts every episode first (truncated)."""
    cfg = ExperimentConfig.from_dict({"env": {"id": "InvertedPendulum-v5"}})
    res = evaluate(Constant(3.0), episodes=4, seed=0, config=cfg)
    assert {r.outcome for r in res.records} == {"terminated"} and res.timeout_rate == 0.0
    assert [r.ret for r in res.records] == [r.length - 1 for r in res.records]  # 1 per upright
    short = cfg.with_overrides({"env.max_episode_steps": 2})
    res = evaluate(Constant(3.0), episodes=4, seed=0, config=short)
    assert {r.outcome for r in res.records} == {"timeout"} and res.timeout_rate == 1.0


def test_best_ranks_gym_evaluations_by_return(trained, tmp_path):
    """NaN success rates must not freeze best at the first evaluation: crafted rows where the
    best return comes second."""
    _, run, _ = trained
    shutil.copytree(run.path, tmp_path / "copy")
    ev = run.evals().head(1)
    ev = pd.concat([ev] * 3, ignore_index=True).assign(
        step=[200, 400, 600], mean_return=[-900.0, -300.0, -600.0]
    )
    ev.to_csv(tmp_path / "copy" / "evals.csv", index=False)
    assert Run(tmp_path / "copy").best_eval()["step"] == 400


# -- lab train / eval / runs / plot / render on a Gymnasium run -------------------------------


def test_lab_train_on_pendulum_writes_return_evaluations_and_timeouts(trained):
    _, run, stdout = trained
    assert run.status()["status"] == "finished" and run.status()["step"] == 600
    ev = run.evals()
    assert ev["step"].tolist() == [200, 400, 600]
    assert ev["episodes"].tolist() == [3, 3, 3]
    assert np.isfinite(ev["mean_return"]).all() and (ev["mean_return"] < 0).all()
    assert (ev["timeout_rate"] == 1.0).all()
    for column in ("success_rate", "collision_rate", "spl", "mean_time_to_goal_s", "spins"):
        assert ev[column].isna().all(), column
    ep = run.episodes()
    assert ep["outcome"].tolist() == ["timeout", "timeout"]  # Pendulum truncates at 200 steps
    assert ep["length"].tolist() == [200, 200]
    best = load_checkpoint(run.best_checkpoint())
    top = ev.loc[ev["mean_return"].idxmax()]
    assert best["step"] == top["step"] == run.best_eval()["step"]
    assert f"best return {top['mean_return']:.4g}" in stdout


def test_training_on_a_terminating_env_labels_its_episodes_terminated(tmp_path):
    """InvertedPendulum's pole falls within a few random steps: the episode rows say
    "terminated" (not the navigation env's "collision"), and progress has no success rate."""
    cfg = ExperimentConfig.from_dict(
        {
            "env": {"id": "InvertedPendulum-v5"},
            "algo": {"name": "sac", "hidden": [16, 16], "learning_starts": 99, "batch_size": 16},
            "train": {"total_steps": 100, "num_envs": 2, "eval_episodes": 1},
        }
    )
    progress: list = []
    result = train_config(cfg, runs_dir=tmp_path, hooks=TrainHooks(on_progress=progress.append))
    ep = result.run.episodes()
    assert len(ep) > 5 and set(ep["outcome"]) == {"terminated"}
    assert progress[-1].episodes == len(ep) and progress[-1].success_rate is None
    assert progress[-1].mean_return is not None


def test_a_stopped_gym_run_resumes_where_it_stopped(trained, tmp_path):
    """Stopped at the step-400 evaluation, then `lab train --resume`: the rows up to 400 are
    those of the uninterrupted run, the rebuilt env starts a fresh 200-step episode at 400,
    and the run ends at its budget with one evaluation per scheduled step."""
    _, whole, _ = trained
    run = create_run(pendulum(), name="stopped", runs_dir=tmp_path)
    result = train_run(run, hooks=TrainHooks(on_eval=lambda step, _: step < 400))
    assert (result.status, result.step) == ("stopped", 400)
    assert main(["train", "--resume", str(run.path), "--runs-dir", str(tmp_path)]) == 0
    assert run.status()["status"] == "finished"
    ev, ref = run.evals(), whole.evals()
    assert ev["step"].tolist() == [200, 400, 600]
    pd.testing.assert_frame_equal(ev.head(2), ref.head(2))
    assert np.isfinite(ev["mean_return"].iloc[2])
    ep = run.episodes()
    assert ep["step"].tolist() == [200, 600] and ep["length"].tolist() == [200, 200]
    assert ep["return"].iloc[0] == whole.episodes()["return"].iloc[0]
    assert load_checkpoint(run.latest_checkpoint())["agent"]["num_steps"] == 600


def test_lab_eval_json_evaluates_a_gym_checkpoint_on_its_env(trained, capsys):
    """The documented keys, null for the navigation metrics; with the training evaluation's
    seed and episode count it repeats best.pt's evaluation row exactly."""
    _, run, _ = trained
    args = ["eval", "--policy", str(run.best_checkpoint()), "--episodes", "3", "--seed", "10000"]
    assert main([*args, "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert list(metrics) == JSON_KEYS
    assert metrics["episodes"] == 3 and metrics["timeout_rate"] == 1.0
    for key in ("success_rate", "collision_rate", "spl", "mean_time_to_goal_s"):
        assert metrics[key] is None, key
    assert metrics["mean_return"] == pytest.approx(run.best_eval()["mean_return"], rel=1e-12)
    assert main(["eval", "--policy", str(run.path), "--episodes", "1"]) == 0
    assert "success_rate: None" in capsys.readouterr().out


def test_lab_eval_with_a_world_on_a_gym_checkpoint_is_one_line(trained, capsys):
    _, run, _ = trained
    assert main(["eval", "--policy", str(run.path), "--world", "empty"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--world: the policy runs Gymnasium env 'Pendulum-v1', which has no worlds" in err


def test_stochastic_playback_rebuilds_the_agent_on_the_gym_env(trained):
    _, run, _ = trained
    policy = load_policy(run.best_checkpoint(), deterministic=False)
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -0.5]], dtype=np.float32)
    actions = policy.act(obs)
    assert actions.shape == (2, 1) and (np.abs(actions) <= 2.0).all()


def test_lab_runs_and_plot_cope_with_a_gym_run(trained, tmp_path, capsys, monkeypatch):
    """`lab runs` names the env; `lab plot` draws the return and leaves the success panel
    empty (no line of NaNs)."""
    from matplotlib.figure import Figure

    _, run, _ = trained
    runs_dir = str(run.path.parent)
    assert main(["runs", "--runs-dir", runs_dir]) == 0
    header, row = capsys.readouterr().out.splitlines()[:2]
    assert dict(zip(header.split(), row.split(), strict=True))["world"] == "Pendulum-v1"
    saved: list[Figure] = []
    savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: [saved.append(fig),
                        savefig(fig, *a, **k)])  # fmt: skip
    out = tmp_path / "curves.png"
    assert main(["plot", "pend", "-o", str(out), "--runs-dir", runs_dir]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    returns, success = saved[0].axes
    assert len(returns.lines) == 1 and len(success.lines) == 0
    assert [t.get_text() for t in success.texts] == ["nothing to show"]


def test_lab_render_refuses_a_gym_checkpoint(trained, tmp_path, capsys):
    _, run, _ = trained
    ckpt = str(run.best_checkpoint())
    assert main(["render", ckpt, "-o", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"lab render: error: {ckpt}: trained on Gymnasium env 'Pendulum-v1'; lab render draws "
        "the navigation env only\n"
    )
    assert not (tmp_path / "x.gif").exists()
