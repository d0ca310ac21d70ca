"""World.resolve: the one rule for what names a world (tests/server/test_world_rule.py: the
engine follows it too)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.sim import NavEnv, World, WorldError


def test_each_kind_of_spec(tmp_path: Path) -> None:
    world = World.preset("escape")
    path = tmp_path / "w.json"
    world.save(path)
    assert World.resolve(world) is world
    assert World.resolve(world.to_dict()) == world
    assert World.resolve("escape") == world
    assert World.resolve(path) == world
    assert World.resolve(str(path)) == world


def test_a_preset_name_wins_over_a_file_of_that_name(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    World.preset("escape").save(tmp_path / "empty")
    assert World.resolve("empty") == World.preset("empty")
    assert NavEnv(world="empty").sim.worlds[0] == World.preset("empty")


def test_errors_say_what_a_world_may_be(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"'moon' is neither a file nor a preset \(empty,"):
        World.resolve("moon")
    bad = tmp_path / "bad.json"
    bad.write_text('{"arena": {"width": -1, "height": 2}}')
    with pytest.raises(WorldError, match=rf"^{bad}: arena"):
        World.resolve(bad)
    with pytest.raises(WorldError, match=r"world: must be a preset name .* got int"):
        World.resolve(3)  # type: ignore[arg-type]
