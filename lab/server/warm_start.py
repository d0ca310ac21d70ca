"""`[train] init_from`: start a run from a policy's weights instead of from scratch.

The source is a checkpoint file, a run (id or folder: its best checkpoint, else its latest) or
a shipped policy's name (resolved by lab.server.policies.resolve_policy). It must have been
trained by the same algorithm, with the same network sizes and the same observation spec
(LiDAR, previous action, robot: what each observation entry means); anything else is refused
naming both sides. The run takes the source's networks (actor and, where the checkpoint has
them, critics and their targets, SAC's temperature) and its observation / reward
normalisation, and starts everything else afresh: optimisers, buffers, the step counter — it
is a new run, whose own steps count from 0.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lab.server.checkpoint import load_checkpoint
from lab.server.config import ExperimentConfig
from lab.server.policies import resolve_policy


def observation_spec(cfg: ExperimentConfig) -> dict[str, Any]:
    """What each observation entry means (and the action scale it feeds back): two configs with
    the same spec give a policy the same inputs."""
    if cfg.is_gym:
        return {"env.id": cfg.env.id}
    return {
        "robot.preset": cfg.robot.preset,
        "robot.allow_reverse": cfg.robot.allow_reverse,
        "lidar.beams": cfg.lidar.beams,
        "lidar.fov": round(cfg.lidar.fov, 9),
        "lidar.range_min": cfg.lidar.range_min,
        "lidar.range_max": cfg.lidar.range_max,
        "env.previous_action": cfg.env.previous_action,
    }


def check_compatible(source: ExperimentConfig, target: ExperimentConfig, where: str) -> None:
    """Refuse a source whose algorithm, network sizes or observation spec differ."""
    if source.algo.name != target.algo.name:
        raise ValueError(
            f"train.init_from: {where} was trained by {source.algo.name}, this run uses "
            f"{target.algo.name}"
        )
    from lab.algos import ALGORITHMS

    default = ALGORITHMS[target.algo.name].defaults.get("hidden")
    hidden = [tuple(c.algo.hparams.get("hidden", default)) for c in (source, target)]
    if hidden[0] != hidden[1]:
        raise ValueError(
            f"train.init_from: {where} has hidden layers {list(hidden[0])}, this run "
            f"{list(hidden[1])}"
        )
    spec, mine = observation_spec(source), observation_spec(target)
    if spec != mine:
        diff = {k for k in spec.keys() | mine.keys() if spec.get(k) != mine.get(k)}
        theirs = ", ".join(f"{k}={spec.get(k)}" for k in sorted(diff))
        ours = ", ".join(f"{k}={mine.get(k)}" for k in sorted(diff))
        raise ValueError(
            f"train.init_from: observation spec differs: {where} has {theirs}; this run has {ours}"
        )


def source_of(cfg: ExperimentConfig, runs_dir: str | Path) -> Path:
    """The checkpoint file `cfg.train.init_from` names (errors name the setting)."""
    try:
        return resolve_policy(cfg.train.init_from, runs_dir)
    except (FileNotFoundError, ValueError) as err:
        raise type(err)(f"train.init_from: {err}") from None


def check_init_from(cfg: ExperimentConfig, runs_dir: str | Path) -> dict[str, Any]:
    """The checkpoint `cfg` starts from, refused (ValueError) unless `cfg` can take it."""
    path = source_of(cfg, runs_dir)
    state = load_checkpoint(path)
    check_compatible(ExperimentConfig.from_dict(state["config"]), cfg, str(path))
    return state


def warm_start(agent: Any, cfg: ExperimentConfig, runs_dir: str | Path) -> tuple[Path, list[str]]:
    """Load the weights `cfg.train.init_from` names into the fresh `agent`; returns the source
    file and the parts loaded."""
    state = check_init_from(cfg, runs_dir)
    return source_of(cfg, runs_dir), agent.load_weights(state["agent"])
