"""How a policy's collisions with static walls begin: was the wall in sight before contact?

    nice -n 19 .venv/bin/python -m experiments.generalist.pilots.static_collisions \\
        generalist > results/pilots/static_collisions.jsonl

Each policy drives the table's 200 episodes of ``escape`` and ``rooms`` (the sets' settings,
``episode_seed(20260, i)``) one at a time in a NavEnv. For every collision it records how many
of the steps just before contact the nearest beam already read the LiDAR's minimum range
(``floor_steps``, counted back from the last observation the policy acted on, at most
``LOOKBACK``), and the gap between that nearest reading and the robot centre's true clearance
to the static geometry at the last observation (``gap_m``). A wall end slipping between beams
would show a gap of centimetres and no floor steps; a robot skimming a wall shows the floor
reading for many steps and a gap of millimetres.

One JSON line per collision, then one summary line per (policy, set).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED
from lab.server import checkpoint_config, load_policy
from lab.server.eval_sets import eval_set
from lab.server.evaluate import episode_seed
from lab.server.policies import resolve_policy
from lab.sim.geometry import clearance_np, compile_world

SETS = ("escape", "rooms")
LOOKBACK = 20  # steps


def collisions(policy_name: str, set_name: str) -> list[dict[str, float]]:
    """One record per collision of ``policy_name`` on ``set_name``'s held-out episodes."""
    path = resolve_policy(policy_name)
    chosen = eval_set(set_name)
    cfg = chosen.configure(checkpoint_config(path))
    policy, worlds = load_policy(path), chosen.worlds()
    floor = cfg.lidar.range_min
    found = []
    env = cfg.make_eval_env(worlds[0])
    for i in range(HELDOUT_EPISODES):
        world = worlds[i % len(worlds)]
        obs, info = env.reset(seed=episode_seed(HELDOUT_SEED, i), options={"world": world})
        seen: list[tuple[float, np.ndarray]] = [(float(np.min(info["ranges"])), info["pose"])]
        while True:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                break
            seen.append((float(np.min(info["ranges"])), info["pose"]))
        if info["outcome"] != "collision":
            continue
        static = compile_world(env.sim.episode_worlds[0] or world, True)
        nearest, pose = seen[-1]
        clearance = float(clearance_np(static, np.array([pose[:2]]))[0])
        at_floor = 0
        for reading, _ in reversed(seen[-LOOKBACK:]):
            if reading > floor + 1e-6:
                break
            at_floor += 1
        gap = round(nearest - clearance, 4)
        found.append({"episode": i, "steps": len(seen), "floor_steps": at_floor, "gap_m": gap})
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("policies", nargs="+", help="shipped policy names or checkpoint paths")
    args = parser.parse_args()
    for name in args.policies:
        for set_name in SETS:
            found = collisions(name, set_name)
            for row in found:
                print(json.dumps({"policy": name, "set": set_name, **row}), flush=True)
            gaps = [r["gap_m"] for r in found]
            summary = {
                "policy": name,
                "set": set_name,
                "collisions": len(found),
                "at_floor_3_steps": sum(r["floor_steps"] >= 3 for r in found),
                "max_gap_m": max(gaps, default=None),
            }
            print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
