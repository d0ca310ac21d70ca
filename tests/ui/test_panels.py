"""Training, curves and checkpoint panels, driven without a browser."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from lab.algos import Policy
from lab.server import Run
from lab.server.checkpoint import checkpoint_config
from lab.server.policies import shipped_policy
from lab.server.recipes import DEFAULT_ALGO, expected_time, recipe_dict, warm_start_algo
from lab.sim import World
from lab.sim.dwa import DWAPlanner
from lab.ui.app import LabApp
from lab.ui.training_panel import expected_text
from tests.ui.helpers import make_server


def test_start_a_tiny_run_from_the_form(app: LabApp) -> None:
    """Every field of the form reaches the started run's config.toml."""
    t = app.training
    t.algo.value = "td3"
    t.total_steps.value = 12_000  # past TD3's 10k warm-up: a budget that can train (it is stopped)
    t.num_envs.value = 1
    t.reward.value = "thesis"
    assert t.weights["progress"].value == 30.0 and t.weights["time"].value == 0.0  # its weights
    t.weights["progress"].value = 12.5
    t.weights["proximity"].value = -0.3
    t.lr.value = 1e-3
    t.batch.value = 64
    t.seed.value = 7
    t.start_button.value = True
    jobs = app.jobs.jobs()
    assert len(jobs) == 1 and t.selected_run_id == jobs[0].id
    cfg = Run(jobs[0].run.path).config  # read back from the run folder
    assert cfg.algo.name == "td3" and cfg.train.total_steps == 12_000 and cfg.train.num_envs == 1
    assert cfg.reward.preset == "thesis"
    assert cfg.reward.weights == {"progress": 12.5, "proximity": -0.3}  # only what was changed
    recipe_algo = {k: v for k, v in recipe_dict("td3")["algo"].items() if k != "name"}
    assert cfg.algo.hparams == {**recipe_algo, "learning_rate": 1e-3, "batch_size": 64}
    assert cfg.train.seed == 7 and jobs[0].run.seed == 7
    assert cfg.make_world().to_dict() == app.doc.world.to_dict()  # the edited world is saved
    assert cfg.env.previous_action is True  # the box starts ticked, like the config's default
    assert cfg.env.previous_scan is False  # and this one unticked, like its default
    t.control.value = "Stop"
    app.jobs.wait(jobs[0].id, timeout=60)
    assert app.jobs.get(jobs[0].id).status in ("stopped", "finished")
    assert not app.jobs.get(jobs[0].id).alive


def test_a_run_started_with_other_observation_settings_records_them(app: LabApp) -> None:
    t = app.training
    t.algo.value = "td3"
    t.total_steps.value = 12_000
    t.num_envs.value = 1
    t.previous_action.value = False
    t.previous_scan.value = True
    t.start_button.value = True
    (job,) = app.jobs.jobs()
    try:
        assert job.run.config.env.previous_action is False
        assert job.run.config.env.previous_scan is True
        resolved = tomllib.loads((job.run.path / "config.toml").read_text())
        assert resolved["env"]["previous_action"] is False
        assert resolved["env"]["previous_scan"] is True
    finally:
        t.control.value = "Stop"
        app.jobs.wait(job.id, timeout=60)


def test_a_bad_form_value_is_reported_by_key_and_starts_nothing(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app.training.total_steps.value = 0
    app.training.start_button.value = True
    assert not app.jobs.jobs()
    assert notes and "train.total_steps" in notes[-1][1]
    app.training.total_steps.value = 1000
    app.training.num_envs.value = 0
    app.training.start_button.value = True
    assert "train.num_envs" in notes[-1][1] and not app.jobs.jobs()
    app.training.num_envs.value = 1
    app.training.lr.value = -0.1
    app.training.start_button.value = True
    assert "learning_rate" in notes[-1][1] and not app.jobs.jobs()


def test_checkpoint_slider_changes_the_playing_policy(run_app: LabApp, tiny_run: Run) -> None:
    app = run_app
    app.training.runs.value = tiny_run.id
    steps = [s for s, _ in tiny_run.checkpoints()]
    assert app.policy.slider.max == steps[-1]  # the slider runs over the steps
    assert app.player.policy_name.endswith(f"step_{steps[-1]}.pt")  # newest first
    latest = app.player.policy
    app.policy.slider.value = 0
    assert app.player.policy_name.endswith(f"step_{steps[0]}.pt")
    assert app.player.policy is not latest
    obs = app.player.env.observation_space.sample()
    assert not np.allclose(app.player.policy.act(obs), latest.act(obs))
    app.policy.jump.value = "Best"
    assert app.player.policy_name.endswith("best.pt") and not app.policy.follow.value
    app.policy.deterministic.value = False
    assert isinstance(app.player.policy, Policy) and not app.player.policy.deterministic


def test_missing_shipped_policy_leaves_the_robot_standing(app: LabApp, tmp_path: Path) -> None:
    assert app.player.policy is None
    assert "No shipped policy" in app.policy.driving_md.content
    assert (
        "missing.pt` is missing (reinstall mapless-lab, or train" in app.policy.driving_md.content
    )


def test_the_shipped_dropdown_switches_between_the_shipped_policies(tiny_run: Run) -> None:
    """With no run shown, "Shipped" picks which of the package's shipped policies drives (the
    default first) and the panel names the world it was trained on; showing a run turns it
    off."""
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=tiny_run.path.parent)
    try:
        choice = app.policy.shipped_choice
        names = ("generalist", "DWA", "cluttered", "empty", "escape", "moving", "random")
        assert tuple(choice.options) == names and not choice.disabled
        assert app.player.policy_name == "shipped:generalist.pt"
        assert "trained on `mixed, mixed_presets layouts`" in app.policy.driving_md.content
        choice.value = "DWA"  # the classical planner drives like a checkpoint
        assert app.player.policy_name == "shipped:dwa.toml"
        assert isinstance(app.player.policy, DWAPlanner)
        assert "dwa.toml (a planner tuned on `random`)" in app.policy.driving_md.content
        for _ in range(5):
            app.player.step_once()  # it drives the player's env
        assert app.player.step == 5
        choice.value = "escape"
        assert app.player.policy_name == "shipped:escape.pt"
        assert "escape.pt (trained on `escape, random start/goal`)" in app.policy.driving_md.content
        app.training.runs.value = tiny_run.id
        assert choice.disabled and app.player.policy_name.startswith(f"{tiny_run.id}:")
        app.training.runs.value = app.training.runs.options[0]  # back to the shipped policy
        assert not choice.disabled and app.player.policy_name == "shipped:escape.pt"
    finally:
        app.close()
        server.stop()


def test_the_train_tab_opens_on_the_default_recipe_and_each_algorithm_on_its_own(
    app: LabApp,
) -> None:
    t = app.training
    assert t.algo.value == DEFAULT_ALGO
    for algo in ("ppo", "sac", "td3", "ddpg", DEFAULT_ALGO):
        t.algo.value = algo
        table = recipe_dict(algo)
        assert t.total_steps.value == table["train"]["total_steps"]
        assert t.num_envs.value == table["train"]["num_envs"]
        assert t.lr.value == table["algo"]["learning_rate"]
        assert t.stop_at.value == table["train"]["stop_at_success"]
        assert t.expected_md.content == expected_text(algo)
        cfg = t.build_config()  # untouched form: exactly the recipe, on the edited world
        assert cfg.algo.name == algo
        assert cfg.algo.hparams == {k: v for k, v in table["algo"].items() if k != "name"}
        for key in ("total_steps", "num_envs", "eval_episodes", "stop_at_success"):
            assert getattr(cfg.train, key) == table["train"][key], key
        every = table["train"]["total_steps"] // 10  # ten checkpoints for the slider
        assert cfg.train.eval_every == cfg.train.checkpoint_every == every
        assert cfg.train.init_from is None
        assert cfg.make_world().to_dict() == app.doc.world.to_dict()


def test_stop_at_success_and_start_from_reach_the_config(tmp_path: Path) -> None:
    shipped = shipped_policy("default").path
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=tmp_path, shipped_policy=shipped)
    try:
        t = app.training
        t.stop_at.value = 0.0
        assert t.build_config().train.stop_at_success is None  # 0: the whole budget
        t.stop_at.value = 0.8
        assert t.build_config().train.stop_at_success == 0.8
        t.start_from.value = "shipped policy"
        source = checkpoint_config(shipped)
        assert t.algo.value == source.algo.name  # the form follows the policy's algorithm
        cfg = t.build_config()
        assert cfg.train.init_from == str(shipped)
        assert cfg.algo.name == source.algo.name  # its weights need its algorithm and network
        assert cfg.algo.hparams["hidden"] == source.algo.hparams["hidden"]
        warm = warm_start_algo(source.algo.name)  # the form shows the fine-tuning settings
        assert t.lr.value == cfg.algo.hparams["learning_rate"] == warm["learning_rate"]
        assert cfg.lidar == source.lidar and cfg.observation_spec() == source.observation_spec()
        t.start_from.value = "selected checkpoint"  # what drives on the Play tab: shipped
        assert t.build_config().train.init_from == str(app.policy.path) == str(shipped)
        t.start_from.value = "scratch"  # back to the recipe's settings
        assert t.lr.value == recipe_dict(source.algo.name)["algo"]["learning_rate"]
        t.start_from.value = "shipped policy"
        t.start_button.value = True  # the run is created: init_from passed its checks
        (job,) = app.jobs.jobs()
        t.control.value = "Stop"
        app.jobs.wait(job.id, timeout=60)
        assert job.run.config.train.init_from == str(shipped)
    finally:
        app.close()
        server.stop()


def test_start_from_a_checkpoint_that_is_not_loaded_says_so(
    app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app.training.start_from.value = "selected checkpoint"
    app.training.start_button.value = True
    assert not app.jobs.jobs()
    assert "Start from: no selected checkpoint is loaded" in notes[-1][1]


def test_the_expected_time_comes_from_the_committed_benchmark() -> None:
    """expected.json is the cluttered benchmark's summary; a median the recipe did not reach in
    most seeds is no expected time."""
    import json

    bench = json.loads((Path(__file__).resolve().parents[2] / "experiments" / "learn" / "results"
                        / "cluttered.json").read_text())  # fmt: skip
    lab = next(s for s in bench["summary"] if s["learner"] == "lab")
    for tag in (80, 90):
        expected = lab[f"median_t{tag}_s"] if 2 * lab[f"reached{tag}"] > lab["seeds"] else None
        assert expected_time(DEFAULT_ALGO, tag / 100) == expected
