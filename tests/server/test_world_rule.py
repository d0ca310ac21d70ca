"""The engine names worlds by World.resolve's rule: experiment configs, evaluation sets."""

from __future__ import annotations

from pathlib import Path

from lab.server import ExperimentConfig
from lab.server.evaluate import resolve_worlds
from lab.sim import World


def test_a_preset_name_wins_over_a_file_of_that_name(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    World.preset("escape").save(tmp_path / "empty")
    (tmp_path / "set").mkdir()
    World.preset("cluttered").save(tmp_path / "set" / "a.json")
    got = resolve_worlds(["empty", tmp_path / "set"])
    assert got == [World.preset("empty"), World.preset("cluttered")]


def test_the_config_and_evaluation_follow_the_same_rule(tmp_path: Path, tiny_dict) -> None:
    path = tmp_path / "held_out.json"
    World.preset("escape").save(path)
    tiny_dict["train"]["eval_worlds"] = ["empty", str(path)]
    cfg = ExperimentConfig.from_dict(tiny_dict)
    expected = [World.preset("empty"), World.preset("escape")]
    assert cfg.make_eval_worlds() == expected
    assert resolve_worlds(cfg.train.eval_worlds) == expected
    inlined = cfg.resolved().train.eval_worlds
    assert inlined[0] == "empty" and inlined[1] == World.preset("escape").to_dict()
