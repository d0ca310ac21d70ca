"""The [search] table: parsing, sampling, decoding, and clear errors for bad declarations."""

from __future__ import annotations

import tomllib

import optuna
import pytest

from lab.server.tune.search_space import SearchSpace, SearchSpaceError

GOOD = """
[search]
"algo.learning_rate" = { type = "float", low = 1e-5, high = 1e-2, log = true }
"algo.hidden" = { type = "categorical", choices = [[16, 16], [32, 32]] }
"algo.n_epochs" = { type = "int", low = 2, high = 8, step = 2 }
[search.reward.weights.progress]
type = "float"
low = 0.0
high = 5.0
"""


def test_flat_and_nested_tables_parse_in_order() -> None:
    space = SearchSpace.from_table(tomllib.loads(GOOD)["search"])
    assert space.keys == [
        "algo.learning_rate",
        "algo.hidden",
        "algo.n_epochs",
        "reward.weights.progress",
    ]
    lr = space.params[0]
    assert (lr.type, lr.low, lr.high, lr.log) == ("float", 1e-5, 1e-2, True)


def test_sampling_stays_in_range_and_decodes_list_choices() -> None:
    space = SearchSpace.from_table(tomllib.loads(GOOD)["search"])
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        trial = study.ask()
        values = space.sample(trial)
        assert 1e-5 <= values["algo.learning_rate"] <= 1e-2
        assert values["algo.hidden"] in ([16, 16], [32, 32])
        assert values["algo.n_epochs"] in (2, 4, 6, 8)
        assert 0.0 <= values["reward.weights.progress"] <= 5.0
        # Optuna stores the list choice as JSON text; decode turns it back into the list
        assert isinstance(trial.params["algo.hidden"], str)
        assert space.decode(trial.params) == values
        study.tell(trial, 0.0)


def test_to_table_round_trips() -> None:
    space = SearchSpace.from_table(tomllib.loads(GOOD)["search"])
    assert SearchSpace.from_table(space.to_table()) == space


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"algo.lr": {"low": 1, "high": 2}}, "algo.lr: missing 'type'"),
        ({"algo.lr": {"type": "flot", "low": 1, "high": 2}}, "'type' must be one of"),
        ({"algo.lr": {"type": "float", "low": 0.1, "high": 0.01}}, "'low' (0.1) must be < 'high'"),
        ({"algo.lr": {"type": "float", "high": 0.01}}, "algo.lr: a float needs 'low'"),
        ({"algo.lr": {"type": "float", "low": 0.0, "high": 1.0, "log": True}}, "log scale"),
        ({"algo.lr": {"type": "float", "low": "a", "high": 1.0}}, "'low' must be a finite float"),
        ({"algo.n": {"type": "int", "low": 1.5, "high": 4}}, "'low' must be a finite int"),
        ({"algo.n": {"type": "int", "low": 1, "high": 4, "step": 0}}, "'step' must be a positive"),
        ({"algo.n": {"type": "int", "low": 1, "high": 4, "log": True, "step": 1}}, "cannot be"),
        (
            {"algo.lr": {"type": "float", "low": 0, "high": 1, "lg": True}},
            "unknown field(s) ['lg']",
        ),
        ({"algo.b": {"type": "categorical", "choices": []}}, "non-empty list 'choices'"),
        ({"algo.b": {"type": "categorical", "choices": [1, 1]}}, "duplicates"),
        ({"algo.b": {"type": "categorical", "choices": [{"a": 1}]}}, "each choice must be"),
        ({"algo.b": {"type": "categorical", "low": 1}}, "unknown field(s) ['low']"),
        ({"algo.b": 3}, "algo.b: expected a table"),
        (
            {
                "algo": {"type": "categorical", "choices": ["x"]},
                "algo.lr": {"type": "float", "low": 0, "high": 1},
            },
            "overlaps with 'algo'",
        ),
        ({}, "[search] is empty"),
    ],
)
def test_bad_declarations_name_the_parameter(table: dict, message: str) -> None:
    with pytest.raises(SearchSpaceError) as err:
        SearchSpace.from_table(table)
    assert message in str(err.value)
    assert str(err.value).startswith("[search]")
