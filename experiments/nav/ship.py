"""Ship a run's checkpoint as a policy of the package (lab/policies/), with its catalogue entry.

    .venv/bin/python -m experiments.nav.ship runs/cluttered_300k-s0/checkpoints/best.pt cluttered
    .venv/bin/python -m experiments.nav.ship --refresh cluttered empty   # re-measure, same files
    .venv/bin/python -m experiments.nav.ship --refresh cluttered --default cluttered

The shipped policies are package data (lab/server/policies.py): this script is where they are
produced. It writes ``lab/policies/<name>.pt`` and that policy's entry in
``lab/policies/policies.json`` — the world it was trained on, its algorithm, robot and training
step, the run it came from, what it observes (`observation_spec`), its SHA-256, and its result
on the held-out set of its row of the navigation table (`table.ROWS`: 200 episodes reset with
`episode_seed(20260, i)`; ``random``: the 100 unseen layouts). ``--row`` picks the row when the
name is not one; ``--refresh`` re-measures files already shipped without changing them;
``--default`` names the policy the browser lab drives first (kept otherwise).

A training checkpoint carries what a bit-exact resume needs: optimiser moments, the partial
PPO rollout or replay buffer, RNG states. A shipped policy only has to drive — deterministically
(`load_policy`) and stochastically (`load_policy(path, deterministic=False)`) — and to seed a
warm start, so the optimiser and rollout states are replaced by those of a freshly built agent
of the same config (empty Adam moments, an empty rollout), and the torch RNG state is dropped.
The network weights and observation/return normalisers are kept exactly. The result is
still a valid checkpoint (`load_checkpoint` accepts it), a fraction of the size. A policy trained
with randomised perturbations (the generalist) ships with its env nominal (`nominal_env`); the
run's own config.toml keeps what it trained with.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
from pathlib import Path
from typing import Any

from lab.server import checkpoint_config, evaluate, load_checkpoint, load_policy
from lab.server.checkpoint import build_agent, save_checkpoint
from lab.server.config import ExperimentConfig
from lab.server.fsio import atomic_write_text
from lab.server.policies import CATALOGUE, DEFAULT, observation_spec, trained_world

from .table import HELDOUT_EPISODES, HELDOUT_SEED, ROWS

REPO = Path(__file__).resolve().parents[2]
POLICIES = REPO / "lab" / "policies"
_TRAINING_ONLY = ("optim", "actor_optim", "critic_optim", "alpha_optim", "rollout")


def slim(state: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint dict with training-only state replaced by a fresh agent's."""
    cfg = ExperimentConfig.from_dict(state["config"])
    fresh = build_agent(cfg).state_dict()["components"]
    agent = dict(state["agent"])
    components = dict(agent["components"])
    for key in _TRAINING_ONLY:
        if key in components:
            components[key] = fresh[key]
    agent["components"] = components
    agent.pop("buffer", None)
    out = {k: v for k, v in state.items() if k not in ("format", "torch_rng")}
    out["agent"] = agent
    if cfg.env.randomize_perturbations:
        out["config"] = nominal_env(state["config"])
    return out


def nominal_env(config: dict[str, Any]) -> dict[str, Any]:
    """A config trained with per-episode perturbations (domain randomisation) with its env
    made nominal: clean LiDAR, exact speeds, no draws. What the policy drives in unless a
    user asks for perturbations (``lab eval --lidar-noise``, the held-out sets) is then the
    same episode everywhere: the browser's player, its stress map and their replays."""
    out = {table: dict(values) if isinstance(values, dict) else values
           for table, values in config.items()}  # fmt: skip
    out.setdefault("lidar", {})["noise_std"] = 0.0
    out.setdefault("robot", {})["speed_error"] = 0.0
    out.setdefault("env", {})["randomize_perturbations"] = False
    return out


def heldout(path: Path, row: str) -> dict[str, Any]:
    """The shipped file's deterministic result on its table row's held-out set."""
    worlds, _target = ROWS[row]
    cfg = checkpoint_config(path)
    res = evaluate(
        load_policy(path), worlds, episodes=HELDOUT_EPISODES, seed=HELDOUT_SEED, config=cfg
    ).to_dict()
    eval_set = trained_world(cfg) if worlds is None else str(Path(worlds).relative_to(REPO))
    keys = ("success_rate", "collision_rate", "timeout_rate", "spl")
    return {
        "eval_set": eval_set,
        "episodes": res["episodes"],
        "seed": HELDOUT_SEED,
        **{k: round(res[k], 4) for k in keys},
    }


def entry(name: str, row: str, source: str | None = None) -> dict[str, Any]:
    """The catalogue entry of lab/policies/<name>.pt, measured from the file itself."""
    path = POLICIES / f"{name}.pt"
    state = load_checkpoint(path)
    cfg = ExperimentConfig.from_dict(state["config"])
    return {
        "name": name,
        "file": path.name,
        "world": trained_world(cfg),
        "algo": cfg.algo.name,
        "robot": cfg.robot.preset,
        "steps": int(state["step"]),
        "source": source or f"run {cfg.name}-s{cfg.train.seed}",
        "observation": observation_spec(cfg),
        "heldout": heldout(path, row),
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
    }


def read_catalogue() -> dict[str, Any]:
    """lab/policies/policies.json ({"default": None, "policies": []} before the first)."""
    path = POLICIES / CATALOGUE
    if not path.is_file():
        return {DEFAULT: None, "policies": []}
    return json.loads(path.read_text())


def write_catalogue(entries: list[dict[str, Any]], default: str | None) -> Path:
    """Merge ``entries`` into the catalogue (by name, sorted), set ``default``, write it."""
    data = read_catalogue()
    by_name = {e["name"]: e for e in data["policies"]}
    by_name.update({e["name"]: e for e in entries})
    default = default or data[DEFAULT]
    if default not in by_name:
        raise ValueError(f"--default: {default!r} is not shipped (shipped: {sorted(by_name)})")
    out = {DEFAULT: default, "policies": [by_name[n] for n in sorted(by_name)]}
    path = POLICIES / CATALOGUE
    atomic_write_text(path, json.dumps(out, indent=2) + "\n")
    return path


def ship(source: str | Path, name: str, row: str | None = None) -> dict[str, Any]:
    """Write the slimmed ``source`` checkpoint to lab/policies/<name>.pt; its catalogue entry."""
    source, row = Path(source), _row(name, row)  # checked before anything is written
    save_checkpoint(POLICIES / f"{name}.pt", slim(load_checkpoint(source)))
    run = source.parent.parent.name if source.parent.name == "checkpoints" else None
    return entry(name, row, f"run {run}" if run else None)


def _row(name: str, row: str | None) -> str:
    """The table row measuring ``name``; the name itself must be a plain word (no dot or
    slash: `resolve_policy` reads those as paths)."""
    if not re.fullmatch(r"[a-z0-9_-]+", name):
        raise ValueError(f"name: must be lower-case letters, digits, _ or -, got {name!r}")
    row = row or name
    if row not in ROWS:
        raise ValueError(f"--row: {row!r} is not a table row (rows: {', '.join(ROWS)})")
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", nargs="?", help="a run's checkpoint (.pt) to ship")
    parser.add_argument("name", nargs="*", help="policy name (with --refresh: the ones to redo)")
    parser.add_argument("--row", help="the table row whose held-out set measures it")
    parser.add_argument("--refresh", action="store_true", help="re-measure shipped files")
    parser.add_argument("--default", help="the policy the browser lab drives first")
    args = parser.parse_args()
    if args.refresh:
        names = [n for n in (args.checkpoint, *args.name) if n]
        old = {e["name"]: e for e in read_catalogue()["policies"]}
        entries = [entry(n, _row(n, args.row), old.get(n, {}).get("source")) for n in names]
    else:
        if args.checkpoint is None or len(args.name) != 1:
            parser.error("give a checkpoint and one name (or --refresh NAME...)")
        entries = [ship(args.checkpoint, args.name[0], args.row)]
    path = write_catalogue(entries, args.default)
    for e in entries:
        h = e["heldout"]
        print(f"{e['name']}: {h['success_rate']:.1%} on {h['episodes']} held-out episodes")
    print(path)


if __name__ == "__main__":
    main()
