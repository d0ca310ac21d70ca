"""Classical planners as policies: a planner file stands where a checkpoint would.

A planner file is TOML: a ``[planner]`` table naming the planner (``name = "dwa"``, the only
one so far: lab.sim.dwa) and its parameters (``[planner.params]``, lab.sim.dwa.DWAParams),
plus the experiment tables that fix the env it drives in — ``[world]`` (the worlds it was
tuned on, what "trained on" means for it), ``[robot]``, ``[lidar]``, ``[env]`` — read as an
`ExperimentConfig` (missing tables take the defaults)::

    [planner]
    name = "dwa"
    source = "experiments/dwa/tune.py"

    [planner.params]
    horizon_s = 1.5
    w_heading = 0.5

    [world]
    preset = "random"

The engine's checkpoint functions (lab.server.checkpoint) recognise a planner file by its
suffix, ``.toml``, and answer for it: ``checkpoint_config`` is its config,
``checkpoint_observation`` that config's observation spec, ``load_policy`` the planner itself
(it is deterministic and runs on the CPU: ``deterministic``, ``seed`` and ``device`` change
nothing, so the browser's fan gets it too). So ``lab eval``, ``lab render``, the navigation table
and the browser lab drive it as they drive a checkpoint. What needs network weights
(``load_checkpoint``: ``lab export``, ``[train] init_from``) refuses it in one line.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lab.server.config import ExperimentConfig
from lab.server.toml_io import dumps_toml
from lab.sim.dwa import DWAParams, DWAPlanner
from lab.sim.robot import resolve_robot

SUFFIX = ".toml"
PLANNERS = ("dwa",)
ENV_TABLES = ("world", "robot", "lidar", "env", "reward")  # what a planner file may hold


@dataclass(frozen=True)
class PlannerFile:
    """A parsed planner file: the planner's name, its parameters, the env it drives in, and
    where its parameters came from (``source``, free text)."""

    name: str
    params: DWAParams
    config: ExperimentConfig
    source: str

    def policy(self) -> DWAPlanner:
        """The planner, for the robot, observation spec and control period of ``config``."""
        cfg = self.config
        robot = resolve_robot(cfg.robot.preset, cfg.robot.allow_reverse)
        return DWAPlanner(robot, cfg.observation_spec(), cfg.env.dt, self.params)


def is_planner_file(path: str | Path) -> bool:
    """Whether ``path`` names a planner file (by its suffix; its content is checked on load)."""
    return Path(path).suffix == SUFFIX


def read_planner(path: str | Path) -> PlannerFile:
    """Parse and validate a planner file; a one-line ValueError names the file and the key
    ("dwa.toml: planner.params.horizon_s: must be a number in [0.2, 5], got 9")."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"planner file not found: {path}")
    try:
        data: dict[str, Any] = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not a readable planner file ({err})") from None
    table = data.pop("planner", None)
    if not isinstance(table, dict):
        raise ValueError(
            f"{path}: not a planner file (no [planner] table; a policy file is a checkpoint "
            f"(.pt) or a planner file (.toml with [planner]))"
        )
    unknown = sorted(set(table) - {"name", "params", "source"})
    if unknown:
        raise ValueError(
            f"{path}: planner.{unknown[0]}: unknown key (allowed: name, params, source)"
        )
    name = table.get("name")
    if name not in PLANNERS:
        raise ValueError(f"{path}: planner.name: must be one of {list(PLANNERS)}, got {name!r}")
    params = table.get("params", {})
    if not isinstance(params, dict):
        raise ValueError(f"{path}: planner.params: must be a table")
    other = sorted(set(data) - set(ENV_TABLES))
    if other:
        allowed = ", ".join(f"[{t}]" for t in ("planner", *ENV_TABLES))
        raise ValueError(f"{path}: {other[0]}: not a planner file's table (allowed: {allowed})")
    try:
        parsed = DWAParams.from_dict(params, prefix="planner.params.")
        config = ExperimentConfig.from_dict(data)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    if config.is_gym:
        raise ValueError(f"{path}: env.id: a planner drives the navigation env only")
    return PlannerFile(str(name), parsed, config, str(table.get("source", "")))


def planner_text(planner: PlannerFile, comment: str = "") -> str:
    """The planner file for ``planner`` (what `read_planner` reads back), ``comment`` lines
    first; the env tables are the config's world, robot, lidar and env tables."""
    cfg = planner.config.to_dict()
    head = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines())
    table = dumps_toml({"planner": {"name": planner.name, "source": planner.source}})
    params = "[planner.params]\n" + dumps_toml(planner.params.to_dict())
    env = dumps_toml({table: cfg[table] for table in ENV_TABLES if table in cfg})
    return "\n".join((head + table, params, env))
