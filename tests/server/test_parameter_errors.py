"""The engine names a bad argument by its parameter (ParameterError); only the CLI says flags."""

from __future__ import annotations

import ast
import pickle
import re
from pathlib import Path

import pytest

import lab.server
from lab.cli import build_parser, main
from lab.cli_errors import flag_of
from lab.server import evaluate
from lab.server.console import parse_overrides, train_cli
from lab.server.errors import ParameterError
from lab.server.runs import create_runs
from lab.server.tune.study import make_sampler
from lab.ui.bench_serve import run_serve_benchmark

LAB = Path(lab.server.__file__).parents[1]


class _Still:
    def act(self, obs):
        return obs[:, :2] * 0.0


@pytest.mark.parametrize(
    ("call", "parameter", "message"),
    [
        (lambda: evaluate(_Still(), "empty", episodes=0), "episodes", "episodes: must be >= 1"),
        (lambda: evaluate(_Still(), "empty", num_envs=0), "num_envs", "num_envs: must be >= 1"),
        (lambda: evaluate(_Still(), "empty", seed=-1), "seed", "seed: must be in 0.."),
        (lambda: create_runs(lab.server.ExperimentConfig(), seeds=0), "seeds", "seeds: must be"),
        (lambda: make_sampler("grid", 0, 1), "sampler", "sampler: must be one of"),
        (lambda: parse_overrides(["x"]), "overrides", "overrides: expected key=value"),
        (lambda: train_cli(None, jobs=0), "jobs", "jobs: must be >= 1, got 0"),
        (
            lambda: train_cli(None, resume="r", seeds=2),
            "resume",
            "resume: cannot be combined with experiment, world, algo, seeds or overrides",
        ),
        (
            lambda: train_cli("x.toml", algo="sac"),
            "algo",
            "algo: cannot be combined with experiment",
        ),
        (lambda: train_cli(None, algo="sac"), "algo", "algo: needs world (or give experiment"),
        (lambda: train_cli(None), "experiment", "experiment: missing: give it, world (a recipe"),
        (lambda: run_serve_benchmark(clients=1), "clients", "clients: must be >= 2"),
        (lambda: run_serve_benchmark(seconds=0), "seconds", "seconds: must be > 0, got 0"),
    ],
)
def test_engine_errors_name_the_parameter(call, parameter: str, message: str) -> None:
    with pytest.raises(ParameterError) as err:
        call()
    assert err.value.parameter == parameter
    assert str(err.value).startswith(message) and "--" not in str(err.value)


def test_a_parameter_error_survives_pickling() -> None:
    """Tuning workers send errors to their parent process."""
    err = pickle.loads(pickle.dumps(ParameterError("trials", "must be >= 1, got 0")))
    assert (err.parameter, err.problem, str(err)) == ("trials", "must be >= 1, got 0", str(err))
    assert str(err) == "trials: must be >= 1, got 0"
    err = pickle.loads(pickle.dumps(ParameterError("algo", "needs {}", ["world"])))
    assert (str(err), err.worded(flag_of)) == ("algo: needs world", "--algo: needs --world")


def test_the_cli_maps_parameters_to_its_flags() -> None:
    assert flag_of("worlds") == "--world" and flag_of("num_envs") == "--num-envs"
    args = build_parser().parse_args(
        ["eval", "--policy", "p", flag_of("worlds"), "empty", flag_of("num_envs"), "3"]
    )
    assert (args.world, args.num_envs) == (["empty"], 3)
    args = build_parser().parse_args(["tune", "x.toml", flag_of("startup_trials"), "2"])
    assert args.startup_trials == 2


def test_the_cli_prints_the_flag(capsys) -> None:
    assert main(["tune", "x.toml", "--trials", "0"]) == 2
    assert capsys.readouterr().err == "lab tune: error: --trials: must be >= 1, got 0\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["train", "x.toml", "--world", "empty"],
            "--world: cannot be combined with EXPERIMENT: give one of the two",
        ),
        (
            ["train", "--resume", "r", "--set", "a=1"],
            "--resume: cannot be combined with EXPERIMENT, --world, --algo, --seeds or --set",
        ),
        (["train", "--algo", "sac"], "--algo: needs --world (or give EXPERIMENT instead)"),
        (["train"], "EXPERIMENT: missing: give it, --world (a recipe on it) or --resume (a run)"),
        (["train", "x.toml", "--set", "novalue"], "--set: expected key=value, got 'novalue'"),
        (["bench", "serve", "--seconds", "0"], "--seconds: must be > 0, got 0.0"),
    ],
)
def test_the_cli_names_every_parameter_of_a_message_by_its_flag(argv, message, capsys) -> None:
    assert main(argv) == 2
    assert capsys.readouterr().err == f"lab {argv[0]}: error: {message}\n"


def test_no_engine_error_spells_a_flag() -> None:
    """No string in a ``raise`` of lab.server or lab.ui (nor sim, algos) names a CLI flag."""
    flag = re.compile(r"(?<![\w-])--[a-z]")
    offenders = []
    for package in ("server", "ui", "sim", "algos"):
        for path in (LAB / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.Raise) or node.exc is None:
                    continue
                texts = [n.value for n in ast.walk(node.exc) if isinstance(n, ast.Constant)]
                if any(isinstance(t, str) and flag.search(t) for t in texts):
                    offenders.append(f"{path.relative_to(LAB)}:{node.lineno}")
    assert offenders == []
