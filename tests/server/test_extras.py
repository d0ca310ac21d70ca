"""A feature whose extra is not installed says which extra to install, in one line (exit 2),
instead of a traceback: `lab bench train` ([sb3]) and `lab export` ([onnx])."""

from __future__ import annotations

import importlib.util

import pytest

from lab.cli import main


def _without(monkeypatch: pytest.MonkeyPatch, module: str) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == module else real(name, *a)
    )


def test_bench_train_without_sb3_says_which_extra_to_install(monkeypatch, capsys) -> None:
    _without(monkeypatch, "stable_baselines3")
    assert main(["bench", "train", "--steps", "4"]) == 2
    assert capsys.readouterr().err == (
        "lab bench: error: lab bench train compares against Stable-Baselines3, which is "
        "not installed: pip install 'mapless-lab[sb3]'\n"
    )


def test_export_without_onnx_says_which_extra_to_install(monkeypatch, capsys, tmp_path) -> None:
    _without(monkeypatch, "onnx")
    assert main(["export", "default", "-o", str(tmp_path / "p.onnx")]) == 2
    assert capsys.readouterr().err == (
        "lab export: error: lab export needs the onnx package: pip install 'mapless-lab[onnx]'\n"
    )
    assert not list(tmp_path.iterdir())
