"""Bad input is refused with one line naming what is wrong, and corrupts nothing: settings that
cannot train (before a run folder exists), files that are not checkpoints, a bad world in an
evaluation folder, a missing study, a full disk, junk rows in the metric files."""

from __future__ import annotations

import errno
import json
import logging

import pytest

import lab.server.recorder
from lab.cli import main
from lab.server import ConfigError, ExperimentConfig, Run, create_run, train_run
from lab.server.trainable import check_memory, memory_need

PPO = {"name": "ppo", "hidden": [16, 16]}


@pytest.mark.parametrize(
    ("algo", "message"),
    [
        ({"learning_starts": 800}, "algo.learning_starts: must be < train.total_steps = 800"),
        (
            {"batch_size": 801},
            "algo.batch_size: must be <= the transitions the run will hold, "
            "min(algo.buffer_size, train.total_steps) = 800, got 801",
        ),
        ({"buffer_size": 64, "batch_size": 65}, "= 64, got 65"),
        (
            {**PPO, "n_steps": 300},
            "algo.n_steps: a rollout of n_steps x train.num_envs = 1200 "
            "steps must fit in train.total_steps = 800",
        ),
        ({**PPO, "n_steps": 100, "batch_size": 401}, "algo.batch_size: must be <= a rollout's"),
    ],
)
def test_settings_that_cannot_train_are_refused(tiny_dict, algo, message) -> None:
    tiny_dict["algo"] = algo if algo.get("name") == "ppo" else {**tiny_dict["algo"], **algo}
    with pytest.raises(ConfigError) as err:
        ExperimentConfig.from_dict(tiny_dict)
    assert message in str(err.value)


def test_lab_train_refuses_them_before_a_run_folder(tmp_path, capsys) -> None:
    toml = tmp_path / "exp.toml"
    toml.write_text(ExperimentConfig.from_dict({"algo": {"name": "sac"}}).to_toml())
    runs = tmp_path / "runs"
    assert (
        main(["train", str(toml), "--set", "train.total_steps=500", "--runs-dir", str(runs)]) == 2
    )
    assert "algo.learning_starts: must be < train.total_steps = 500" in capsys.readouterr().err
    assert not runs.exists() or not list(runs.iterdir())


def test_a_buffer_larger_than_the_machine_is_refused_before_a_folder(tiny_config, tmp_path):
    huge = tiny_config.with_overrides({"algo.buffer_size": 10**12})
    need = memory_need(huge)["algo.buffer_size"]
    assert need == 10**12 * (2 * 41 + 2 + 2) * 4  # 36 beams + 5: obs 41, 2 actions, float32
    with pytest.raises(ConfigError, match=r"^algo.buffer_size: the replay buffer would need .* "
                       r"GiB, more than this machine's .* GiB of memory$"):  # fmt: skip
        create_run(huge, runs_dir=tmp_path)
    assert not any(tmp_path.iterdir())
    with pytest.raises(ConfigError, match=r"^algo.hidden: the networks would need"):
        check_memory(tiny_config.with_overrides({"algo.hidden": [200_000, 200_000]}))
    check_memory(tiny_config)  # the usual sizes fit


@pytest.mark.parametrize("command", ["eval --policy /etc/passwd", "export /etc/passwd -o x.onnx"])
def test_a_file_that_is_no_checkpoint_is_one_line(command, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(command.split()) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [
        f"lab {command.split()[0]}: error: /etc/passwd: not a readable checkpoint "
        "(not a torch checkpoint file)"
    ]


def test_a_bad_world_in_an_eval_folder_is_named(tiny_config, tmp_path, capsys):
    run = create_run(tiny_config.with_overrides({"train.total_steps": 200}), runs_dir=tmp_path)
    train_run(run)
    worlds = tmp_path / "worlds"
    worlds.mkdir()
    (worlds / "a_good.json").write_text(json.dumps({"arena": {"width": 3, "height": 3}}))
    (worlds / "b_bad.json").write_text(json.dumps({"arena": {"width": -3, "height": 3}}))
    assert main(["eval", "--policy", str(run.latest_checkpoint()), "--world", str(worlds),
                 "--episodes", "1"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err == f"lab eval: error: {worlds / 'b_bad.json'}: arena.width: must be > 0, got -3"


def test_report_on_a_missing_study_creates_no_database(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "--report", "--study", "missing"]) == 2
    assert "no such study" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_a_full_disk_during_training_is_one_line(tiny_config, tmp_path, monkeypatch, capsys):
    run = create_run(tiny_config, runs_dir=tmp_path)

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(run.path / "episodes.csv"))

    monkeypatch.setattr(lab.server.recorder.CsvLog, "flush", full)
    assert main(["train", "--resume", str(run.path)]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert (
        last == f"lab train: error: [Errno 28] No space left on device: '{run.path}/episodes.csv'"
    )
    assert run.status()["status"] == "failed"


def test_junk_metric_rows_are_skipped_with_a_warning(tiny_config, tmp_path, caplog):
    run = create_run(tiny_config.with_overrides({"train.total_steps": 400}), runs_dir=tmp_path)
    train_run(run)
    good = Run(run.path).best_eval()
    with (run.path / "evals.csv").open("a") as f:
        f.write("999,2,3.0,0,0,1,5,1,0\n")  # success rate 3.0
        f.write("junk\n")
        f.write("1000,2,0.5,0.5,0,0.5,1,1,0,7,7\n")  # too many fields
    caplog.set_level(logging.WARNING, "lab.server.metrics_io")
    evals = run.evals()
    assert evals["step"].max() == 400 and evals["success_rate"].max() <= 1.0
    assert run.best_eval()["step"] == good["step"]
    assert "evals.csv: skipped 3 malformed row(s)" in caplog.text
    from lab.server.console import runs_table

    assert runs_table(str(tmp_path))["best_success"].max() <= 1.0
