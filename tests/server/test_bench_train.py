"""`lab bench train` without its extra: one line naming what to install, not a traceback."""

from __future__ import annotations

import importlib.util

from lab.cli import main


def test_bench_train_without_sb3_says_which_extra_to_install(monkeypatch, capsys) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "stable_baselines3" else real(name, *a),
    )
    assert main(["bench", "train", "--steps", "4"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "lab bench: error: lab bench train compares against Stable-Baselines3, which is "
        "not installed: pip install 'mapless-lab[sb3]'\n"
    )
