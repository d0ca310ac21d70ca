"""`[train] init_from`: start a run from a policy's weights instead of from scratch.

The source is a checkpoint file, a run (id or folder: its best checkpoint, else its latest) or
a shipped policy's name (resolved by lab.server.policies.resolve_policy). It must have been
trained by the same algorithm, with the same network sizes and the same observation spec
(LiDAR, previous action, robot: what each observation entry means); anything else is refused
naming both sides. The run takes the source's networks (actor and, where the checkpoint has
them, critics and their targets, SAC's temperature) and its observation / reward
normalisation, and starts everything else afresh: optimisers, buffers, the step counter — it
is a new run, whose own steps count from 0. A run set up by `with_source_settings` (`lab bench
learn --init-from`, the Train tab's "Start from") fine-tunes with the algorithm's warm-start
recipe (`lab.server.recipes.warm_start_algo`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from lab.algos import ALGORITHMS
from lab.server.checkpoint import checkpoint_observation, load_checkpoint
from lab.server.config import ExperimentConfig
from lab.server.policies import resolve_policy
from lab.server.recipes import warm_start_algo


def _robot(cfg: ExperimentConfig) -> dict[str, Any]:
    """The robot settings a policy's actions (and its previous action) are scaled by."""
    return {"robot.preset": cfg.robot.preset, "robot.allow_reverse": cfg.robot.allow_reverse}


def _spec_fields(spec: Any) -> dict[str, Any]:
    """An ObservationSpec as comparable settings (the arena diagonal is only a record)."""
    if spec is None:
        return {}
    fields = {f"observation.{k}": v for k, v in dataclasses.asdict(spec).items()}
    fields.pop("observation.arena_diagonal", None)
    fields["observation.beams"] = len(fields.pop("observation.beam_angles"))
    fields["observation.beam_angles"] = tuple(round(a, 6) for a in spec.beam_angles)
    return fields


def check_compatible(
    source: ExperimentConfig, source_spec: Any, target: ExperimentConfig, where: str
) -> None:
    """Refuse a source whose algorithm, network sizes, robot or observation spec differ."""
    if source.algo.name != target.algo.name:
        raise ValueError(
            f"train.init_from: {where} was trained by {source.algo.name}, this run uses "
            f"{target.algo.name}"
        )
    default = ALGORITHMS[target.algo.name].defaults.get("hidden")
    hidden = [tuple(c.algo.hparams.get("hidden", default)) for c in (source, target)]
    if hidden[0] != hidden[1]:
        raise ValueError(
            f"train.init_from: {where} has hidden layers {list(hidden[0])}, this run "
            f"{list(hidden[1])}"
        )
    if source.is_gym or target.is_gym:
        theirs, mine = {"env.id": source.env.id}, {"env.id": target.env.id}
    else:
        theirs = {**_robot(source), **_spec_fields(source_spec)}
        mine = {**_robot(target), **_spec_fields(target.observation_spec())}
    diff = sorted(k for k in theirs.keys() | mine.keys() if theirs.get(k) != mine.get(k))
    if diff:
        shown = [k for k in diff if k != "observation.beam_angles"] or diff
        a = ", ".join(f"{k}={theirs.get(k)}" for k in shown)
        b = ", ".join(f"{k}={mine.get(k)}" for k in shown)
        raise ValueError(
            f"train.init_from: observation spec differs: {where} has {a}; this run has {b}"
        )


OBSERVATION_KEYS = {
    "robot": None,
    "lidar": None,
    "env": ("obs_version", "goal_range", "previous_action", "previous_scan"),
}


def with_source_settings(data: dict[str, Any], source: ExperimentConfig) -> dict[str, Any]:
    """Config tables `data` (TOML layout) with what a run needs to take `source`'s weights:
    its algorithm and network sizes (the rest of the `[algo]` table is the algorithm's warm
    start recipe, `recipes.warm_start_algo`), robot, LiDAR and observation settings."""
    src = source.to_dict()
    name = src["algo"]["name"]
    hidden = src["algo"].get("hidden", ALGORITHMS[name].defaults.get("hidden"))
    out = {**data, "algo": {**warm_start_algo(name), "name": name}}
    if hidden is not None:
        out["algo"]["hidden"] = list(hidden)
    for table, keys in OBSERVATION_KEYS.items():
        if keys is None:
            out[table] = dict(src[table])
        else:
            env = dict(out.get(table, {}))
            env.update({k: src[table][k] for k in keys if k in src[table]})
            out[table] = env
    return out


def source_of(cfg: ExperimentConfig, runs_dir: str | Path) -> Path:
    """The checkpoint file `cfg.train.init_from` names (errors name the setting)."""
    try:
        return resolve_policy(cfg.train.init_from, runs_dir)
    except (FileNotFoundError, ValueError) as err:
        raise type(err)(f"train.init_from: {err}") from None


def check_init_from(cfg: ExperimentConfig, runs_dir: str | Path) -> tuple[Path, dict[str, Any]]:
    """The checkpoint `cfg` starts from (its file and its state), refused (ValueError) unless
    `cfg` can take it."""
    path = source_of(cfg, runs_dir)
    try:
        state = load_checkpoint(path)
    except ValueError as err:  # not a checkpoint: a planner file, a corrupt file
        raise ValueError(f"train.init_from: {err}") from None
    source = ExperimentConfig.from_dict(state["config"], stored=True)
    check_compatible(source, checkpoint_observation(path), cfg, str(path))
    return path, state


def warm_start(agent: Any, cfg: ExperimentConfig, runs_dir: str | Path) -> tuple[Path, list[str]]:
    """Load the weights `cfg.train.init_from` names into the fresh `agent`; returns the source
    file and the parts loaded."""
    path, state = check_init_from(cfg, runs_dir)
    return path, agent.load_weights(state["agent"])
