"""The engine names a bad argument by its parameter (ParameterError); only the CLI says flags."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import pytest

import lab.server
from lab.cli import build_parser, main
from lab.cli_errors import flag_of
from lab.server import evaluate
from lab.server.errors import ParameterError
from lab.server.runs import create_runs
from lab.server.tune.study import make_sampler

SERVER = Path(lab.server.__file__).parent
# console.py is the CLI's own driver (lab train | eval ... only), which speaks in flags.
CLI_DRIVERS = {"console.py"}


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


def test_no_engine_error_spells_a_flag() -> None:
    raised_flag = re.compile(r"raise \w+\(\s*f?[\"']--[a-z]")
    offenders = [
        str(path.relative_to(SERVER))
        for path in SERVER.rglob("*.py")
        if path.name not in CLI_DRIVERS and raised_flag.search(path.read_text())
    ]
    assert offenders == []
