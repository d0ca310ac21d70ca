"""Copy a run's checkpoint into experiments/policies/ as a small shipped policy.

    .venv/bin/python -m experiments.nav.ship runs/cluttered-s1/checkpoints/best.pt cluttered.pt

A training checkpoint carries what a bit-exact resume needs: optimiser moments, the partial
PPO rollout or replay buffer, RNG states. A shipped policy only has to drive — deterministically
(`load_policy`) and stochastically (`load_policy(path, deterministic=False)`, which rebuilds
the agent) — so the optimiser and rollout states are replaced by those of a freshly built agent
of the same config (empty Adam moments, an empty rollout), and the torch RNG state is dropped.
The network weights and observation/return normalisers are kept exactly. The result is
still a valid checkpoint (`load_checkpoint` accepts it), a fraction of the size.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lab.server import load_checkpoint
from lab.server.checkpoint import build_agent, save_checkpoint
from lab.server.config import ExperimentConfig

POLICIES = Path(__file__).resolve().parents[1] / "policies"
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
    return out


def ship(source: str | Path, name: str) -> Path:
    """Write the slimmed `source` checkpoint to experiments/policies/<name>; returns the path."""
    dest = POLICIES / name
    save_checkpoint(dest, slim(load_checkpoint(source)))
    return dest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="a run's checkpoint (.pt)")
    parser.add_argument("name", help="file name under experiments/policies/, e.g. cluttered.pt")
    args = parser.parse_args()
    dest = ship(args.checkpoint, args.name)
    print(f"{dest}: {dest.stat().st_size} bytes (from {Path(args.checkpoint).stat().st_size})")


if __name__ == "__main__":
    main()
