"""Default recipes: the experiment a user gets for each algorithm when they do not choose.

Each algorithm's recipe is the best setting `lab bench learn` found for time to competence on
this project's reference machine (2 CPU cores, no GPU): ``<algo>.toml`` beside this module, an
ordinary experiment file without a world. `lab train --world W`, the browser's Train tab and
`lab bench learn`'s ``lab`` learners start from them; how they were found, and what did not
win, is in experiments/README.md ("Time to competence"). A warm start (``[train] init_from``)
trains with ``warm_start_algo``: the recipe with ``finetune.toml``'s changes.
"""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from lab.server.config import ExperimentConfig
from lab.server.config_sections import ConfigError

# the recipe that wins time to competence: what a user who does not choose gets
DEFAULT_ALGO = "sac"
ALGOS = ("ppo", "sac", "td3", "ddpg")
FINETUNE_FILE = "finetune.toml"  # per algorithm: what a warm start changes in its recipe


def recipe_dict(algo: str = DEFAULT_ALGO) -> dict[str, Any]:
    """The recipe's tables (TOML layout), without a world."""
    if algo not in ALGOS:
        raise ConfigError(f"algo.name: no recipe for {algo!r} (allowed: {', '.join(ALGOS)})")
    text = resources.files(__name__).joinpath(f"{algo}.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def warm_start_algo(algo: str) -> dict[str, Any]:
    """The `[algo]` table a warm start of `algo` trains with: its recipe's, with the
    fine-tuning changes of ``finetune.toml`` on top."""
    text = resources.files(__name__).joinpath(FINETUNE_FILE).read_text(encoding="utf-8")
    return {**recipe_dict(algo)["algo"], **tomllib.loads(text).get(algo, {})}


def recipe(algo: str = DEFAULT_ALGO, world: dict[str, Any] | None = None) -> ExperimentConfig:
    """The validated recipe of `algo`, training on `world` (a `[world]` table; default the
    `cluttered` preset)."""
    data = recipe_dict(algo)
    if world is not None:
        data["world"] = world
    return ExperimentConfig.from_dict(data)


def world_table(world: str) -> dict[str, Any]:
    """The `[world]` table that trains on `world`: a preset name or a world JSON file."""
    from lab.sim import World

    if world in World.presets():
        return {"preset": world}
    if Path(world).is_file():
        return {"path": str(Path(world).resolve())}
    raise ConfigError(
        f"world: {world!r} is neither a preset ({', '.join(World.presets())}) nor a world file"
    )


EXPECTED_FILE = "expected.json"  # written by experiments/learn/run.py from the committed bench


def benchmark_entry(algo: str) -> dict[str, Any] | None:
    """The committed cluttered `lab bench learn` summary of `algo`'s recipe (None: the recipe
    was not benchmarked)."""
    path = resources.files(__name__).joinpath(EXPECTED_FILE)
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))["recipes"].get(algo)


def expected_time(algo: str, threshold: float = 0.90) -> float | None:
    """Median training seconds the committed `lab bench learn` run took `algo`'s recipe to
    reach `threshold` held-out success on `cluttered`; None where the median is not a time the
    recipe reached it (half of its seeds or more never did within the budget) or the recipe
    was not benchmarked."""
    entry = benchmark_entry(algo)
    tag = round(threshold * 100)
    if entry is None or 2 * entry.get(f"reached{tag}", 0) <= entry["seeds"]:
        return None
    return entry.get(f"median_t{tag}_s")
