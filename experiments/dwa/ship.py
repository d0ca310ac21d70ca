"""Write the shipped DWA planner's catalogue entry (lab/policies/policies.json, name "DWA").

    .venv/bin/python -m experiments.dwa.ship

The planner file, lab/policies/dwa.toml, is written by experiments/dwa/tune.py; this measures
it as experiments/nav/ship.py measures a shipped checkpoint — 200 held-out episodes reset with
``episode_seed(20260, i)`` on the 100 unseen random layouts (lab.server.eval_sets' ``random``
set, 400-step episodes) — and merges its entry into the catalogue, next to the networks.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from experiments.dwa.tune import PLANNER_FILE, tune_worlds
from experiments.nav.ship import write_catalogue
from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED
from lab.server import checkpoint_config, evaluate, load_policy
from lab.server.eval_sets import eval_set
from lab.server.policies import observation_spec, trained_world

NAME = "DWA"
HELDOUT_SET = "random"


def entry(path: Path = PLANNER_FILE) -> dict[str, Any]:
    """The catalogue entry of the planner file, measured from the file itself."""
    cfg = checkpoint_config(path)
    chosen = eval_set(HELDOUT_SET)
    res = evaluate(
        load_policy(path),
        chosen.worlds(),
        episodes=HELDOUT_EPISODES,
        seed=HELDOUT_SEED,
        config=chosen.configure(cfg),
    ).to_dict()
    keys = ("success_rate", "collision_rate", "timeout_rate", "spl")
    return {
        "name": NAME,
        "file": path.name,
        "world": trained_world(cfg),
        "algo": "dwa",
        "robot": cfg.robot.preset,
        "steps": 0,
        "source": f"experiments/dwa/tune.py (tuned on {', '.join(tune_worlds())})",
        "observation": observation_spec(cfg),
        "heldout": {
            "eval_set": "experiments/nav/eval_worlds/random_heldout",
            "episodes": res["episodes"],
            "seed": HELDOUT_SEED,
            **{k: round(res[k], 4) for k in keys},
        },
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
    }


def main() -> None:
    e = entry()
    print(f"{e['name']}: {e['heldout']['success_rate']:.1%} on {e['heldout']['episodes']} episodes")
    print(write_catalogue([e], None))


if __name__ == "__main__":
    main()
