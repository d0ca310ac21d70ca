"""The Policy folder, driven without a browser: "Latest", "Follow latest" and "Evaluate here"."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from lab.server import Run, shipped_policy
from lab.ui.app import LabApp
from tests.ui.conftest import running_lab
from tests.ui.helpers import evaluate_here


def driving(app: LabApp) -> str:
    """The checkpoint file that drives now."""
    return app.player.policy_name.rpartition(":")[2]


def test_latest_jumps_back_to_the_newest_checkpoint(run_app: LabApp, tiny_run: Run) -> None:
    app = run_app
    app.training.runs.value = tiny_run.id
    steps = tiny_run.checkpoints()
    app.policy.slider.value = 0  # Home: snaps to the first checkpoint
    assert driving(app) == steps[0][1].name and app.policy.slider.value == steps[0][0]
    app.policy.jump.value = "Latest"
    assert driving(app) == steps[-1][1].name
    assert app.policy.slider.value == steps[-1][0]  # the box shows the step
    assert "(latest)" in app.policy.driving_md.content


def test_with_follow_latest_off_a_new_checkpoint_does_not_take_over(
    growing: tuple[LabApp, Run],
) -> None:
    app, run = growing
    app.training.runs.value = run.id
    newest = run.latest_checkpoint()
    app.policy.follow.value = False
    shutil.copy(newest, run.checkpoint_dir / "step_800.pt")  # training goes on
    app.policy.poll()
    assert driving(app) == newest.name  # still the one that drove
    assert app.policy.slider.max == 800  # but the slider offers it
    assert app.policy.slider.value == int(newest.stem.removeprefix("step_"))
    app.policy.follow.value = True  # ticked again: the newest drives at once
    assert driving(app) == "step_800.pt"
    assert app.policy.slider.value == 800
    shutil.copy(newest, run.checkpoint_dir / "step_1000.pt")
    app.policy.poll()
    assert driving(app) == "step_1000.pt"


def test_choosing_an_older_checkpoint_unticks_follow_latest(growing: tuple[LabApp, Run]) -> None:
    app, run = growing
    app.training.runs.value = run.id
    first = run.checkpoints()[0][1].name
    assert app.policy.follow.value
    app.policy.slider.value = 0  # what the page's slider sends
    assert driving(app) == first and not app.policy.follow.value
    shutil.copy(run.latest_checkpoint(), run.checkpoint_dir / "step_800.pt")
    app.policy.poll()
    assert driving(app) == first  # the user's choice stands
    app.policy.slider.value = app.policy.slider.max  # the newest by hand: nothing to untick
    app.policy.follow.value = True
    app.policy.slider.value = app.policy.slider.max
    assert app.policy.follow.value


def test_evaluate_here_runs_in_the_world_as_edited(shipped_app: LabApp) -> None:
    """The shipped policy reaches an open goal; walled off through the editor, it cannot,
    and the rates "Evaluate here" reports say so."""
    app = shipped_app
    assert app.player.policy_name == f"shipped:{shipped_policy('default').path.name}"
    app.editor.random_start_goal.value = False  # the fixed pair: (-1, 0) to (1, 1)
    open_goal = evaluate_here(app, 4)
    assert open_goal["episodes"] == 4 and open_goal["success_rate"] >= 0.75, open_goal
    assert "goal 100%" in app.policy.eval_md.content or "goal 75%" in app.policy.eval_md.content

    gx, gy = app.doc.data["goal"]["x"], app.doc.data["goal"]["y"]
    for x, y, yaw in [(0, -1, 0), (0, 1, 0), (-1, 0, math.pi / 2), (1, 0, math.pi / 2)]:
        x, y = gx + 0.45 * x, gy + 0.45 * y
        app.editor.add_at("segment", x, 0.0)  # an 0.8 m wall, along x, in the open...
        app.editor.drag_to(x, y, yaw)  # ...then put round the goal
    walled = evaluate_here(app, 4)
    assert walled["success_rate"] == 0.0, walled
    assert walled["collision_rate"] + walled["timeout_rate"] == pytest.approx(1.0)
    assert "goal 0%" in app.policy.eval_md.content


def test_a_gymnasium_run_shows_its_curves_but_never_drives(
    tmp_path: Path, notes: list[tuple[str, str]]
) -> None:
    from lab.server import ExperimentConfig, train_config

    gym = ExperimentConfig.from_dict(
        {
            "env": {"id": "Pendulum-v1"},
            "algo": {"name": "sac", "hidden": [16, 16], "learning_starts": 100, "batch_size": 32},
            "train": {"total_steps": 400, "eval_every": 200, "eval_episodes": 1},
        }
    )
    run = train_config(gym, runs_dir=tmp_path / "runs", name="pendulum").run
    assert run.checkpoints() and run.best_checkpoint() is not None
    with running_lab(tmp_path / "runs", None, world="empty") as app:
        shipped = driving(app)
        app.training.refresh_runs()
        app.training.runs.value = run.id
        assert "Pendulum-v1" in app.policy.driving_md.content
        assert app.policy.slider.disabled and driving(app) == shipped  # the shipped one drives
        app.policy.jump.value = "Best"
        assert driving(app) == shipped and any("Pendulum-v1" in body for _, body in notes)
        app.policy.poll(force=True)
        assert driving(app) == shipped
        assert len(app.curves.return_plot.data[0]) > 0  # its episodes still plot


def test_another_policy_clears_what_was_said_about_the_last_one(
    run_app: LabApp, tiny_run: Run
) -> None:
    """The "Evaluate here" report and the outcome counters belong to the policy that drove;
    Jump to and Follow latest belong to runs."""
    app = run_app
    assert not app.policy.jump.visible and app.policy.follow.disabled  # the shipped policy
    app.training.runs.value = tiny_run.id
    assert app.policy.jump.visible and not app.policy.follow.disabled
    evaluate_here(app, 2)
    assert app.policy.eval_md.content
    app.player.counts["goal"] = 3  # (as if three episodes had reached the goal)
    app.policy.slider.value = 0
    assert app.policy.eval_md.content == "" and app.policy.last_result is None
    assert app.player.counts == {"goal": 0, "collision": 0, "timeout": 0}
    app.policy.deterministic.value = False  # the same checkpoint, sampled: counters go on
    app.player.counts["goal"] = 1
    app.policy.deterministic.value = True
    assert app.player.counts["goal"] == 1
    app.training.runs.value = app.training.runs.options[0]
    assert not app.policy.jump.visible and app.policy.follow.disabled
