"""[train] device: validated names, a clear error for a device this machine lacks, and the CPU
path unchanged bit for bit ("auto" on a machine without a GPU is the CPU)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from experiments.gpu.learning_benchmark import main as benchmark_main
from lab.algos import resolve_device
from lab.cli import main
from lab.server import (
    ConfigError,
    ExperimentConfig,
    evaluate,
    load_checkpoint,
    load_policy,
    train_config,
)
from lab.server.policies import resolve_policy

TINY = {
    "env": {"max_episode_steps": 40},
    "algo": {"name": "sac", "hidden": [16], "learning_starts": 50, "batch_size": 16},
    "train": {"total_steps": 120, "num_envs": 2, "checkpoint_every": 120, "eval_every": 60,
              "eval_episodes": 2, "log_every": 60},
}  # fmt: skip
NO_GPU = not torch.cuda.is_available()


@pytest.mark.parametrize("bad", ["gpu", "cuda:", "CUDA", "cuda:x", 0])
def test_bad_device_names_are_config_errors(bad) -> None:
    with pytest.raises(ConfigError, match=r'train\.device: must be "auto", "cpu", "cuda" or'):
        ExperimentConfig.from_dict({"train": {"device": bad}})


@pytest.mark.parametrize("name", ["auto", "cpu", "cuda", "cuda:3"])
def test_good_names_validate_anywhere(name) -> None:
    assert ExperimentConfig.from_dict({"train": {"device": name}}).train.device == name


def test_default_is_the_cpu() -> None:
    assert ExperimentConfig().train.device == "cpu"
    assert resolve_device("cpu") == torch.device("cpu")


@pytest.mark.skipif(not NO_GPU, reason="checks the error on a machine without a GPU")
def test_a_missing_gpu_fails_before_training(tmp_path) -> None:
    assert resolve_device("auto") == torch.device("cpu")
    cfg = ExperimentConfig.from_dict({**TINY, "train": {**TINY["train"], "device": "cuda"}})
    with pytest.raises(
        ConfigError, match=r"train\.device: 'cuda' requested, but torch sees no CUDA"
    ):
        train_config(cfg, runs_dir=tmp_path)
    assert not list(tmp_path.iterdir())  # no run folder was made
    with pytest.raises(ValueError, match="device: 'cuda:1' requested"):
        evaluate(lambda obs: obs, None, episodes=1, device="cuda:1")
    assert main(["eval", "--policy", "default", "--episodes", "1",
                 "--device", "cuda"]) == 2  # fmt: skip


def _trained(tmp_path, device: str) -> dict:
    cfg = ExperimentConfig.from_dict({**TINY, "train": {**TINY["train"], "device": device}})
    result = train_config(cfg, runs_dir=tmp_path / device)
    state = load_checkpoint(result.run.latest_checkpoint())
    return {"evals": result.run.evals().drop(columns=["wall_s"], errors="ignore"), **state}


def test_cpu_and_auto_train_identically_here(tmp_path) -> None:
    cpu, auto = _trained(tmp_path, "cpu"), _trained(tmp_path, "auto" if NO_GPU else "cpu")
    for a, b in zip(cpu["policy"]["layers"], auto["policy"]["layers"], strict=True):
        if a["kind"] == "linear":
            torch.testing.assert_close(a["weight"], b["weight"], rtol=0, atol=0)
    np.testing.assert_array_equal(cpu["evals"]["success_rate"], auto["evals"]["success_rate"])


def test_the_gpu_benchmark_runs_on_the_cpu(tmp_path) -> None:
    out = tmp_path / "bench.json"
    exp = tmp_path / "tiny.toml"
    exp.write_text(ExperimentConfig.from_dict(TINY).to_toml())
    assert benchmark_main(["--experiment", str(exp), "--steps", "120", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    rows = {row["device"]: row for row in record["rows"]}
    assert rows["cpu"]["steps"] == 120 and rows["cpu"]["steps_per_s"] > 0
    assert [e["step"] for e in rows["cpu"]["evals"]] == [30, 60, 90, 120]
    if NO_GPU:
        assert rows["cuda"] == {"device": "cuda", "skipped": "torch sees no CUDA GPU"}
    assert record["machine"]["torch"] == torch.__version__


def test_load_policy_on_a_device() -> None:
    path = resolve_policy("default")
    obs = np.zeros((3, 41), np.float32)
    np.testing.assert_array_equal(
        load_policy(path, device="cpu").act(obs), load_policy(path).act(obs)
    )
    stochastic = load_policy(path, deterministic=False, device="auto" if NO_GPU else "cpu")
    assert stochastic.act(obs).shape == (3, 2)
    if NO_GPU:
        with pytest.raises(ConfigError, match="device: 'cuda' requested"):
            load_policy(path, device="cuda")


def test_device_choices_offer_each_gpu_torch_sees(monkeypatch) -> None:
    from lab.server import device_choices

    if NO_GPU:
        assert device_choices() == ("cpu", "auto", "cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 3)
    assert device_choices() == ("cpu", "auto", "cuda", "cuda:1", "cuda:2")
