"""Policies by reference — a checkpoint file, a run, or a shipped policy by name — and the
catalogue of the shipped ones.

The shipped policies are package data: ``lab/policies/<name>.pt`` and their catalogue
``lab/policies/policies.json``, found through ``importlib.resources``, so a lab installed from
a wheel drives the same policies as a clone of the repository. The repository keeps one copy
of each file, the package's; ``experiments/nav/ship.py`` produces them (a run's checkpoint,
slimmed) and writes each one's catalogue entry: the world it was trained on, what it observes
(`observation_spec`), its held-out result and the file's SHA-256, which
``tests/server/test_shipped_policies.py`` checks against the file. The catalogue also names
the ``default`` policy (the one the browser lab drives first); ``default`` is an alias of one
entry, not a second copy of its file.

`resolve_policy` is the one place a user's policy reference becomes a checkpoint path: every
command that takes a policy (``lab eval --policy``, ``lab render``, ``lab export``, the
browser lab, a training run started from a policy) goes through it, so all of them accept the
same references and fail with the same messages, which say what is missing and how to get it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from lab.server.config import ExperimentConfig
from lab.server.runs import Run, find_runs
from lab.sim import World

CATALOGUE = "policies.json"
DEFAULT = "default"
_REINSTALL = "reinstall the package (pip install --force-reinstall mapless-lab)"


@dataclass(frozen=True)
class ShippedPolicy:
    """One shipped policy, as its catalogue entry records it.

    ``heldout`` is its result on held-out episodes no training or model selection used:
    ``eval_set`` (the world or layout folder), ``episodes``, ``seed``, ``success_rate``,
    ``collision_rate``, ``timeout_rate``, ``spl``. ``observation`` is `observation_spec` of the
    config it was trained with. ``aliases`` are other names it answers to (``default``).
    """

    name: str
    path: Path
    world: str
    algo: str
    robot: str
    steps: int
    source: str
    observation: dict[str, Any]
    heldout: dict[str, Any]
    sha256: str
    aliases: tuple[str, ...] = ()

    @property
    def available(self) -> bool:
        """Whether its file is there (an installed package always has it)."""
        return self.path.is_file()

    def to_dict(self) -> dict[str, Any]:
        """The catalogue fields plus ``path``, ``aliases`` and ``available`` (plain JSON)."""
        return {
            "name": self.name,
            "aliases": list(self.aliases),
            "path": str(self.path),
            "available": self.available,
            "world": self.world,
            "algo": self.algo,
            "robot": self.robot,
            "steps": self.steps,
            "source": self.source,
            "observation": self.observation,
            "heldout": self.heldout,
            "sha256": self.sha256,
        }


def shipped_dir() -> Path:
    """The folder of the installed package's shipped policies (lab/policies/)."""
    folder = resources.files("lab").joinpath("policies")
    if not isinstance(folder, Path):  # a zip import: torch.load and the UI need real files
        raise FileNotFoundError(f"shipped policies: {folder} is not a folder on disk; {_REINSTALL}")
    return folder


def _catalogue() -> dict[str, Any]:
    path = shipped_dir() / CATALOGUE
    if not path.is_file():
        raise FileNotFoundError(
            f"no shipped policies: {path} is missing from the installed package; {_REINSTALL}"
        )
    return json.loads(path.read_text())


def shipped_policies() -> list[ShippedPolicy]:
    """Every shipped policy in catalogue order, the default one first."""
    data = _catalogue()
    default = data[DEFAULT]
    folder = shipped_dir()
    found = [
        ShippedPolicy(
            name=entry["name"],
            path=folder / entry["file"],
            world=entry["world"],
            algo=entry["algo"],
            robot=entry["robot"],
            steps=int(entry["steps"]),
            source=entry["source"],
            observation=entry["observation"],
            heldout=entry["heldout"],
            sha256=entry["sha256"],
            aliases=(DEFAULT,) if entry["name"] == default else (),
        )
        for entry in data["policies"]
    ]
    return sorted(found, key=lambda p: p.name != default)


def shipped_policy(name: str) -> ShippedPolicy:
    """The shipped policy called ``name`` (or the alias ``default``), its file checked.

    A name the catalogue does not have raises a ``ValueError`` listing the names; a listed
    policy whose file is missing a ``FileNotFoundError`` saying which file and how to get it."""
    policies = shipped_policies()
    chosen = next((p for p in policies if name == p.name or name in p.aliases), None)
    if chosen is None:
        raise ValueError(f"no shipped policy named {name!r} (shipped: {_names(policies)})")
    if not chosen.available:
        raise FileNotFoundError(
            f"shipped policy {chosen.name!r}: its file {chosen.path} is missing; {_REINSTALL}, "
            f"or in a clone of the repository restore it: git checkout -- "
            f"lab/policies/{chosen.path.name}"
        )
    return chosen


def resolve_policy(ref: str | Path, runs_dir: str | Path = "runs") -> Path:
    """The checkpoint file a policy reference names. In this order:

    1. an existing file — that checkpoint (its content is checked when it is loaded);
    2. an existing folder — that run's ``best.pt``, else its newest ``step_<N>.pt``;
    3. a shipped policy's name (`shipped_policies`, ``lab policies``) or ``default``;
    4. a run id, or a group of one run, under ``runs_dir`` — as 2.

    Shipped names come before run ids so that ``default`` or ``cluttered`` means the same
    policy on every machine; a run of the same name is still reached by its folder
    (``runs/cluttered``). Nothing is loaded. A reference that names nothing raises one line
    that says what is missing and how to get it: ``FileNotFoundError`` for a path that does
    not exist ("checkpoint not found: PATH"), a run without checkpoints, a shipped policy
    whose file is missing or a name nothing has; ``ValueError`` for a group of several runs.
    """
    text = str(ref)
    path = Path(text)
    if path.is_file():
        return path
    if path.is_dir():
        return _run_checkpoint(Run(path))
    if path.suffix or len(path.parts) > 1:  # a path, and no shipped name looks like one
        raise FileNotFoundError(f"checkpoint not found: {text}")
    policies = shipped_policies()
    if any(text == p.name or text in p.aliases for p in policies):
        return shipped_policy(text).path
    runs = _runs_named(text, runs_dir)
    if len(runs) == 1:
        return _run_checkpoint(runs[0])
    if runs:
        ids = ", ".join(r.id for r in runs)
        raise ValueError(f"policy {text!r} is a group of {len(runs)} runs ({ids}): name one")
    raise FileNotFoundError(
        f"policy {text!r}: not a checkpoint file, a run folder, a run in {runs_dir}/ nor a "
        f"shipped policy (shipped: {_names(policies)})"
    )


def _run_checkpoint(run: Run) -> Path:
    found = run.best_checkpoint() or run.latest_checkpoint()
    if found is None:
        raise FileNotFoundError(
            f"run {run.id} has no checkpoints yet (it writes one every "
            f"train.checkpoint_every steps; resume it to continue training)"
        )
    return found


def _runs_named(name: str, runs_dir: str | Path) -> list[Run]:
    """The run ``name`` or the runs of group ``name`` under ``runs_dir`` ([] if none)."""
    try:
        return find_runs(name, runs_dir)
    except (FileNotFoundError, ValueError):
        return []


def _names(policies: list[ShippedPolicy]) -> str:
    return ", ".join(sorted([a for p in policies for a in (p.name, *p.aliases)]))


def trained_world(config: ExperimentConfig) -> str:
    """The world a checkpoint was trained on, as its config (`checkpoint_config`) names it:
    the preset; for a saved world, the preset it is a copy of (same arena and obstacles, so
    Edit → Preset loads it), with "random start/goal" where the preset's fixed ones were left
    out; else the world file's stem or the saved world's own name. A ``world.generator`` in
    place of the world's own is named after it ("mixed, mixed_presets layouts")."""
    name = _world_name(config)
    generator = config.world.generator
    return name if generator is None else f"{name}, {generator} layouts"


def _world_name(config: ExperimentConfig) -> str:
    world = config.world
    if world.preset:
        return world.preset
    if world.path:
        return Path(world.path).stem
    inline = world.inline or {}
    for name in World.presets():
        preset = World.preset(name).to_dict()
        if all(preset.get(k) == inline.get(k) for k in ("arena", "obstacles", "procedural")):
            same = all(preset.get(k) == inline.get(k) for k in ("start", "goal"))
            return name if same else f"{name}, random start/goal"
    return str(inline.get("name") or "an unnamed world")


def observation_spec(config: ExperimentConfig) -> dict[str, Any]:
    """What a navigation policy trained with ``config`` observes, in the layout NavEnv's
    docstring tables: ``size`` entries, the LiDAR's beams (field of view in degrees, range
    clip in metres, noise), the goal (distance over the arena diagonal, sin and cos of its
    bearing) and whether the previous action and the previous scan are appended. The goal's
    scale is the config's ObservationSpec's: the arena diagonal for version 1, the fixed goal
    range for version 2."""
    lidar = config.lidar
    spec = config.observation_spec()
    scale = "arena diagonal" if spec.version == 1 else f"{spec.goal_range:g} m (clipped to 1)"
    return {
        "size": spec.size,
        "lidar_beams": lidar.beams,
        "lidar_fov_deg": round(math.degrees(lidar.fov), 6),
        "lidar_range_m": [lidar.range_min, lidar.range_max],
        "lidar_noise_std_m": lidar.noise_std,
        "goal": f"distance / {scale}, sin and cos of the bearing",
        "previous_action": spec.previous_action,
        "previous_scan": spec.previous_scan,
    }


def describe_observation(spec: dict[str, Any]) -> str:
    """One line for `observation_spec`'s dict, e.g. "41: 36 beams 360° 0.12–3.5 m, goal,
    previous action"."""
    lo, hi = spec["lidar_range_m"]
    text = f"{spec['size']}: {spec['lidar_beams']} beams {spec['lidar_fov_deg']:g}° {lo:g}–{hi:g} m"
    if spec["lidar_noise_std_m"]:
        text += f" ±{spec['lidar_noise_std_m']:g} m"
    text += ", goal" + (", previous action" if spec["previous_action"] else "")
    return text + (", previous scan" if spec.get("previous_scan") else "")
