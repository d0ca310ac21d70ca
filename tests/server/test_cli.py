"""The headless CLI: train, runs, eval --json, plot, export, and one-line errors."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from lab.cli import main
from lab.server import find_runs, load_checkpoint, load_policy

SHIPPED = str(Path(__file__).parents[2] / "lab" / "policies" / "cluttered.pt")

JSON_KEYS = [
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_return",
    "mean_time_to_goal_s",
]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A two-seed group trained through `lab train` (module-scoped: trained once)."""
    import copy

    from lab.server import ExperimentConfig
    from tests.server.conftest import TINY

    root = tmp_path_factory.mktemp("cli")
    data = copy.deepcopy(TINY)
    data["train"].update(total_steps=200, checkpoint_every=100, eval_every=100)
    (root / "tiny.toml").write_text(ExperimentConfig.from_dict(data).to_toml())
    runs = str(root / "runs")
    code = main(["train", str(root / "tiny.toml"), "--seeds", "2", "--runs-dir", runs,
                 "--set", "algo.learning_rate=1e-3"])  # fmt: skip
    assert code == 0
    return root, runs


def test_train_makes_a_seed_group_and_runs_lists_it(trained, capsys):
    _, runs = trained
    group = find_runs("tiny", runs)
    assert [r.id for r in group] == ["tiny-s0", "tiny-s1"]
    assert group[1].config.algo.hparams["learning_rate"] == 1e-3
    assert main(["runs", "--runs-dir", runs]) == 0
    out = capsys.readouterr().out
    assert "tiny-s0" in out and "tiny-s1" in out and "finished" in out


def test_runs_shows_each_runs_best_success_rate(trained, capsys, tmp_path):
    """The column is the best evaluation's success rate (the tiny runs never succeed, so two
    copies get crafted evals: the best row is not the last one)."""
    _, runs = trained
    for name, rates in (("a-s0", [0.25, 0.75, 0.5]), ("b-s0", [0.0, 0.125, 0.0])):
        shutil.copytree(f"{runs}/tiny-s0", tmp_path / name)
        ev = pd.read_csv(tmp_path / name / "evals.csv").head(1)
        ev = pd.concat([ev] * 3, ignore_index=True).assign(step=[100, 200, 300], success_rate=rates)
        ev.to_csv(tmp_path / name / "evals.csv", index=False)
    assert main(["runs", "--runs-dir", str(tmp_path)]) == 0
    header, *rows = capsys.readouterr().out.splitlines()
    assert header.split()[-1] == "best_success"
    assert {r.split()[0]: float(r.split()[-1]) for r in rows} == {"a-s0": 0.75, "b-s0": 0.125}


def test_runs_lists_a_run_whose_config_no_longer_validates(trained, capsys, tmp_path):
    _, runs = trained
    shutil.copytree(f"{runs}/tiny-s0", tmp_path / "old-s0")
    config = tmp_path / "old-s0" / "config.toml"
    config.write_text(config.read_text().replace("batch_size", "batch"))
    assert main(["runs", "--runs-dir", str(tmp_path)]) == 0
    assert "old-s0" in capsys.readouterr().out


def test_eval_json_prints_exactly_the_documented_keys(trained, capsys, tmp_path):
    root, _ = trained
    from lab.sim import World

    World.preset("empty").save(tmp_path / "a.json")
    World.preset("escape").save(tmp_path / "b.json")
    ckpt = str(root / "runs" / "tiny-s0" / "checkpoints" / "best.pt")
    args = ["eval", "--policy", ckpt, "--episodes", "3", "--seed", "1", "--json"]
    assert main([*args, "--world", "empty", "--world", str(tmp_path)]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert list(metrics) == JSON_KEYS
    assert metrics["episodes"] == 3
    assert metrics["success_rate"] + metrics["collision_rate"] + metrics["timeout_rate"] == (
        pytest.approx(1.0)
    )
    assert main(["eval", "--policy", str(root / "runs" / "tiny-s1"), "--episodes", "2"]) == 0
    assert "success_rate" in capsys.readouterr().out


def test_export_onnx_matches_torch(trained, tmp_path):
    import onnxruntime as ort

    root, _ = trained
    ckpt = root / "runs" / "tiny-s0" / "checkpoints" / "step_200.pt"
    out = tmp_path / "policy.onnx"
    assert main(["export", str(ckpt), "-o", str(out)]) == 0
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 41)).astype(np.float32)
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    (onnx_actions,) = session.run(["action"], {"obs": obs})
    torch_actions = load_policy(ckpt)(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(onnx_actions, torch_actions, rtol=1e-5, atol=1e-6)


def test_plot_draws_a_png_for_a_group_and_a_run(trained, tmp_path, capsys):
    root, runs = trained
    out = tmp_path / "curves.png"
    assert (
        main(["plot", "tiny", str(root / "runs" / "tiny-s1"), "-o", str(out), "--runs-dir", runs])
        == 0
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert capsys.readouterr().out == f"{out}\n"


def test_plot_prints_the_file_it_wrote_when_the_output_has_no_suffix(trained, tmp_path, capsys):
    _, runs = trained
    assert main(["plot", "tiny", "-o", str(tmp_path / "curves"), "--runs-dir", runs]) == 0
    written = tmp_path / "curves.png"
    assert capsys.readouterr().out == f"{written}\n"
    assert written.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "curves").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "missing.toml"], "experiment file not found: missing.toml"),
        (["train", "bad.toml"], "train.num_envs: must be greater than or equal to 1, got 0"),
        (["train", "--resume", "nope"], "no run or group named 'nope'"),
        (["train", "bad.toml", "--set", "novalue"], "--set: expected key=value"),
        (["eval", "--policy", "missing.pt"], "checkpoint not found: missing.pt"),
        (["eval", "--policy", "bad.toml"], "bad.toml: not a planner file (no [planner] table"),
        (["eval", "--policy", "good.toml/x"], "checkpoint not found: good.toml/x"),
        (["plot", "nope", "-o", "x.png"], "no run or group named 'nope'"),
        (["export", "missing.pt", "-o", "x.onnx"], "checkpoint not found"),
        (["export", SHIPPED, "-o", "."], "-o: . is a folder; give the ONNX file to write"),
        (["eval", "--policy", SHIPPED, "--num-envs", "0"], "--num-envs: must be >= 1, got 0"),
        (["eval", "--policy", SHIPPED, "--seed", "-1"], "--seed: must be in 0..2147483647, got -1"),
        (["eval", "--policy", SHIPPED, "--episodes", "0"], "--episodes: must be >= 1, got 0"),
        (["train", "good.toml", "--jobs", "0"], "--jobs: must be >= 1, got 0"),
        (["train", "good.toml", "--seeds", "0"], "--seeds: must be >= 1, got 0"),
        (["render", SHIPPED, "-o", "x.gif", "--every", "0"], "--every: must be >= 1, got 0"),
        (["render", SHIPPED, "-o", "x.gif", "--speed", "0"], "--speed: must be a finite number"),
        (["render", SHIPPED, "-o", "x.gif", "--episodes", "0"], "--episodes: must be >= 1"),
    ],
)
def test_user_errors_are_one_line_with_exit_code_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text("[train]\nnum_envs = 0\n")
    (tmp_path / "good.toml").write_text(
        "[algo]\nlearning_starts = 5\nbatch_size = 5\n[train]\ntotal_steps = 10\n"
    )
    assert main([*argv, "--runs-dir", "runs"] if argv[0] in ("train", "plot") else argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    runs = tmp_path / "runs"
    assert not runs.exists() or not any(runs.iterdir()), "a failed command left a run folder"


def test_a_checkpoint_that_would_run_code_is_refused_without_running_it(tmp_path, capsys):
    """A pickled object whose unpickling calls os.mkdir: the weights-only loader refuses the
    file with one clear line (lab eval: exit 2), and the directory is never made."""
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (os.mkdir, (str(marker),))

    state = {**load_checkpoint(SHIPPED), "policy": Payload()}
    evil = tmp_path / "evil.pt"
    torch.save(state, evil)
    torch.load(evil, weights_only=False)  # the file really does run code when fully unpickled
    assert marker.is_dir()
    marker.rmdir()

    with pytest.raises(ValueError, match=r"refused: .*could run code .*GLOBAL posix\.mkdir"):
        load_checkpoint(evil)
    assert main(["eval", "--policy", str(evil), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "evil.pt: refused:" in err and err.count("\n") == 1 and "weights_only" not in err
    assert not marker.exists()
