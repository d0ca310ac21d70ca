"""The Policy folder's "Device": where playback and "Evaluate here" run the policy.

This machine has no GPU: the tests prove the CPU path (the default, and "auto" resolving to it)
and that a device the machine lacks, or a policy that fails to move to one, is named in the UI
and changes nothing.
"""

from __future__ import annotations

import pytest
import torch

from lab.server import device_choices
from lab.ui.app import LabApp
from tests.ui.helpers import evaluate_here

NO_GPU = not torch.cuda.is_available()


def policy_device(app: LabApp) -> torch.device:
    """Where the driving policy's weights are."""
    return next(app.player.policy.parameters()).device


def test_the_policy_runs_on_the_cpu_by_default(shipped_app: LabApp) -> None:
    app = shipped_app
    assert app.policy.device.value == "cpu"
    assert tuple(app.policy.device.options) == device_choices()
    assert policy_device(app) == torch.device("cpu")
    assert app.policy.driving_md.content.endswith("· on cpu")
    result = evaluate_here(app, 2)
    assert result["episodes"] == 2 and "on cpu" in app.policy.eval_md.content


@pytest.mark.skipif(not NO_GPU, reason="auto is the GPU where there is one")
def test_auto_without_a_gpu_drives_on_in_place_on_the_cpu(shipped_app: LabApp) -> None:
    app = shipped_app
    before = app.player.policy
    app.player.step_once()
    pose = app.player.env.pose
    app.policy.device.value = "auto"
    assert app.policy.device_name == "cpu" and app.policy.device.value == "auto"
    assert app.player.policy is not before and policy_device(app) == torch.device("cpu")
    assert app.player.env.pose == pose  # reloaded in place: the same episode goes on
    assert evaluate_here(app, 2)["episodes"] == 2


@pytest.mark.skipif(not NO_GPU, reason="needs a machine without a GPU")
@pytest.mark.parametrize("setting", ["cuda", "cuda:3"])
def test_a_missing_gpu_is_named_and_changes_nothing(
    shipped_app: LabApp, notes: list[tuple[str, str]], setting: str
) -> None:
    app = shipped_app
    app.policy.device.value = "auto"
    before = app.player.policy
    app.policy.device.value = setting
    title, body = notes[-1]
    assert title == "Device"
    assert body.startswith(f"Device: '{setting}' requested, but torch sees no CUDA GPU (torch ")
    assert body.endswith('use "cpu"')
    assert app.policy.device.value == "auto"  # the dropdown names where it still runs
    assert app.policy.device_name == "cpu" and app.player.policy is before
    assert evaluate_here(app, 2)["episodes"] == 2  # and the lab evaluates there


def test_a_value_no_device_spells_is_named_with_the_allowed(
    shipped_app: LabApp, notes: list[tuple[str, str]]
) -> None:
    app = shipped_app
    before = app.player.policy
    app.policy.device.value = "gpu"  # what a tampered or stale page could send
    assert notes[-1] == (
        "Device",
        """Device: must be "auto", "cpu", "cuda" or "cuda:N", got 'gpu'""",
    )
    assert app.policy.device.value == "cpu" and app.player.policy is before


@pytest.mark.skipif(not NO_GPU, reason="on a GPU machine the move succeeds")
def test_a_policy_that_fails_to_move_keeps_running_where_it_ran(
    shipped_app: LabApp, notes: list[tuple[str, str]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """torch claims a GPU (the check passes) but this CPU build cannot move the weights."""
    app = shipped_app
    before, name = app.player.policy, app.policy.path.name
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    app.policy.device.value = "cuda"
    title, body = notes[-1]
    assert title == "Device" and body.startswith(f"Device: {name} could not run on cuda (")
    assert body.endswith("it keeps running on cpu")
    assert app.policy.device.value == "cpu" and app.policy.device_name == "cpu"
    assert app.player.policy is before and policy_device(app) == torch.device("cpu")
    monkeypatch.undo()
    assert evaluate_here(app, 2)["episodes"] == 2


def test_a_stochastic_policy_follows_the_device(shipped_app: LabApp) -> None:
    app = shipped_app
    app.policy.deterministic.value = False
    app.policy.device.value = "auto"
    assert not app.player.policy.deterministic  # the checkpoint's exported policy, sampling
    assert policy_device(app) == torch.device("cuda" if not NO_GPU else "cpu")
    assert "stochastic · on " in app.policy.driving_md.content
