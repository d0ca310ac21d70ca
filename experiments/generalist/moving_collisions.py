"""Where a policy's collisions on the `moving` held-out set come from.

    nice -n 19 .venv/bin/python -m experiments.generalist.moving_collisions \\
        generalist moving runs/generalist_pscan-s0/checkpoints/best.pt ...

Each policy (a shipped name or a checkpoint) drives the table's 200 `moving` episodes (the
set's configuration, reset with ``episode_seed(20260, i)``, as `lab.server.evaluate` resets
them). Every collision is classified at the step it happens:

* ``static``: the robot touches a wall or a standing obstacle (its clearance to the static
  geometry alone is within its radius);
* otherwise a mover hit it or it hit a mover, and the nearest mover's bearing in the robot
  frame says from where: ``mover_front`` (within ±45° of the heading), ``mover_back``
  (beyond ±135°) or ``mover_side``;
* ``slow``: of all collisions, those whose last command asked for less than a quarter of
  v_max (the robot turning on the spot or creeping when it was hit).

Prints one JSON object per policy and line; results/moving_collisions.jsonl holds the committed
run (the shipped generalist and moving specialist, then the 5 seeds of `generalist` and of
`generalist_pscan`, each its `best.pt`, all of the 128×128 recipe on `mixed` alone);
results/moving_collisions_presets.jsonl the 5 seeds of the current recipe (`mixed_presets`).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED
from lab.server import checkpoint_config, load_policy
from lab.server.eval_sets import eval_set
from lab.server.evaluate import episode_seed
from lab.server.policies import resolve_policy
from lab.sim.geometry import clearance_np, compile_world

SLOW = 0.25  # of v_max


def classify(policy_name: str, episodes: int = HELDOUT_EPISODES) -> dict[str, Any]:
    """Outcome counts on `moving`, collisions split by what was hit and from where."""
    path = resolve_policy(policy_name)
    chosen = eval_set("moving")
    cfg = chosen.configure(checkpoint_config(path))
    policy = load_policy(path)
    (world,) = chosen.worlds()
    env = cfg.make_eval_env(world)
    static = compile_world(world, static_only=True)
    radius, v_max = env.robot.radius, env.robot.v_max
    counts = dict.fromkeys(
        ("goal", "timeout", "static", "mover_front", "mover_side", "mover_back", "slow"), 0
    )
    for i in range(episodes):
        obs, info = env.reset(seed=episode_seed(HELDOUT_SEED, i))
        while True:
            action = policy.act(obs)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        if info["outcome"] != "collision":
            counts[info["outcome"]] += 1
            continue
        v, _ = env.robot.velocities(np.clip(action, -1, 1))
        counts["slow"] += int(float(v) < SLOW * v_max)
        x, y, yaw = info["pose"]
        if clearance_np(static, np.array([[x, y]]))[0] <= radius + 1e-6:
            counts["static"] += 1
            continue
        movers = [o for o in env.sim.current_obstacles(0) if any(o.velocity or ())]
        nearest = min(movers, key=lambda o: math.hypot(o.x - x, o.y - y))
        bearing = abs(math.remainder(math.atan2(nearest.y - y, nearest.x - x) - yaw, 2 * math.pi))
        side = "front" if bearing < math.pi / 4 else "back" if bearing > 3 * math.pi / 4 else "side"
        counts[f"mover_{side}"] += 1
    return {"policy": policy_name, "file": path.name, "episodes": episodes, **counts}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("policies", nargs="+", help="shipped policy names or checkpoint paths")
    parser.add_argument("--episodes", type=int, default=HELDOUT_EPISODES)
    args = parser.parse_args(argv)
    for name in args.policies:
        print(json.dumps(classify(name, args.episodes)), flush=True)


if __name__ == "__main__":
    main()
