"""Reading an experiment file for tuning: the config, plus the search space it declares.

An experiment file for `lab tune` is an ordinary experiment file with one more table,
`[search]` (see `search_space`), which `lab train` ignores. The table is taken out here and
the rest validated by `ExperimentConfig.from_dict`,
with relative paths resolved against the file's folder as `load_config` does. Without a
`[search]` table the algorithm's default space is used (`defaults.default_search_space`).

`check_space` then asks the config validation about every searched key at the ends of its
range (every choice, for categoricals), so an unknown key or a range the config cannot hold
fails before the first trial instead of in the middle of a study.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lab.server import ConfigError, ExperimentConfig
from lab.server.config import read_toml
from lab.server.tune.defaults import default_search_space
from lab.server.tune.search_space import SearchSpace, SearchSpaceError

# Config keys a study sets itself (searching the seed would make trials irreproducible).
RESERVED_KEYS = frozenset({"train.seed"})


@dataclass(frozen=True)
class TuneExperiment:
    """An experiment file as `lab tune` sees it."""

    path: Path
    config: ExperimentConfig
    space: SearchSpace
    declared: bool  # True when the file has a [search] table, False for the default space

    @property
    def default_study_name(self) -> str:
        """The experiment's `name`, else the file's stem."""
        return self.config.name or self.path.stem


def load_experiment(path: str | Path) -> TuneExperiment:
    """Read ``path``: validate the config (minus `[search]`) and parse and check the space."""
    path = Path(path)
    data = read_toml(path)
    table = data.pop("search", None)
    try:
        config = ExperimentConfig.from_dict(data, base_dir=path.parent)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    space = SearchSpace.from_table(table) if table is not None else default_search_space(config)
    check_space(config, space)
    return TuneExperiment(path=path, config=config, space=space, declared=table is not None)


def check_space(config: ExperimentConfig, space: SearchSpace) -> None:
    """Raise SearchSpaceError unless every value the space can produce at its ends is a
    valid config value of the declared kind (an integer setting searched as a float is
    refused: most of its draws would be invalid)."""
    if config.train.eval_episodes < 1:
        raise SearchSpaceError(
            "lab tune scores trials by evaluation: train.eval_episodes must be >= 1"
        )
    for param in space.params:
        if param.key in RESERVED_KEYS:
            raise SearchSpaceError(
                f"[search] {param.key}: set by lab tune itself (trial seed = base seed + trial "
                "number); it cannot be searched"
            )
        for value in param.extremes():
            try:
                resolved = config.with_overrides({param.key: value})
            except ConfigError as err:
                raise SearchSpaceError(f"[search] {param.key} = {value!r}: {err}") from None
            held = _lookup(resolved.to_dict(), param.key)
            if param.type == "float" and isinstance(held, int) and not isinstance(held, bool):
                raise SearchSpaceError(
                    f'[search] {param.key}: the config holds an integer here; use type = "int"'
                )


def _lookup(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node
