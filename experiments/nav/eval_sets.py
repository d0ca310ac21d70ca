"""Write the held-out evaluation sets of the navigation table as plain JSON files.

    .venv/bin/python -m experiments.nav.eval_sets

`experiments.nav.table` evaluates row R on `HELDOUT_EPISODES` episodes, episode i reset with
`episode_seed(HELDOUT_SEED, i)` in world i mod |worlds|. This writes what those resets give —
each episode's seed, world, start pose and goal — to `eval_sets/<row>.json`, so the set can be
read (and driven) without this code, and so that `tests/server/test_eval_sets.py` notices when
a change to the simulator's start/goal sampling would silently change the held-out set:

    {"row": "cluttered", "heldout_seed": 20260, "experiment": "cluttered_300k.toml",
     "episodes": [{"index": 0, "seed": ..., "world": "cluttered",
                   "start": {"x": ..., "y": ..., "yaw": ...}, "goal": {"x": ..., "y": ...}}, ...]}

The start/goal sampling keeps clearance for the robot, so each row uses the env settings of
the experiment file its shipped policy was trained with (`ROW_EXPERIMENTS`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from experiments.nav.table import HELDOUT_EPISODES, HELDOUT_SEED, ROWS
from lab.server import load_config
from lab.server.evaluate import episode_seed, resolve_worlds

HERE = Path(__file__).resolve().parent
OUT = HERE / "eval_sets"
ROW_EXPERIMENTS = {
    "empty": "empty_100k.toml",
    "cluttered": "cluttered_300k.toml",
    "escape": "escape_ppo.toml",
    "random": "random.toml",
    "moving": "moving_400k.toml",
}


def eval_set(row: str, episodes: int = HELDOUT_EPISODES) -> dict[str, Any]:
    """Row ``row``'s held-out episodes: seed, world name, start pose and goal of each."""
    from lab.sim import NavEnv

    cfg = load_config(HERE / ROW_EXPERIMENTS[row])
    heldout_worlds = ROWS[row][0]  # None: the training world
    worlds = resolve_worlds(heldout_worlds) if heldout_worlds else cfg.make_eval_worlds()
    env = NavEnv(world=worlds[0], shortest_path=False, **cfg.env_kwargs())
    out = []
    for i in range(episodes):
        seed = episode_seed(HELDOUT_SEED, i)
        world = worlds[i % len(worlds)]
        _, info = env.reset(seed=seed, options={"world": world})
        x, y, yaw = (round(float(v), 6) for v in info["pose"])
        gx, gy = (round(float(v), 6) for v in env.goal)
        out.append({
            "index": i, "seed": seed, "world": world.name,
            "start": {"x": x, "y": y, "yaw": yaw}, "goal": {"x": gx, "y": gy},
        })  # fmt: skip
    env.close()
    return {
        "row": row,
        "heldout_seed": HELDOUT_SEED,
        "experiment": ROW_EXPERIMENTS[row],
        "episodes": out,
    }


def write_eval_sets(out: Path = OUT) -> list[Path]:
    """Write every row's set to ``out/<row>.json``; returns the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for row in ROW_EXPERIMENTS:
        path = out / f"{row}.json"
        path.write_text(json.dumps(eval_set(row), indent=1) + "\n", encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":
    for p in write_eval_sets():
        print(p)
