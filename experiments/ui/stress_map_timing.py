"""How long the browser lab's stress map takes: one map, and an edit until the map is repainted.

    PYTHONPATH=. .venv/bin/python experiments/ui/stress_map_timing.py [--repeats 5] [--json]

The shipped default policy (lab/policies/cluttered.pt) on `cluttered` with the thesis start/goal:
(1) `lab.server.stress_map` and `goal_map` at the lab's default grid (24 cells a side, square
cells, 4 headings: 1840 episodes), wall time per call after a warm-up; (2) in a running lab
(no browser) with the Stress tab's map on, an obstacle moved with `WorldDoc.place` until the new
map is on the floor (`StressPanel.computed_at`), i.e. the debounce + the background map + the
image, while playback plays. Prints medians; `--json` the raw numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import torch

from lab.server import (
    GridSpec,
    checkpoint_config,
    goal_map,
    load_policy,
    shipped_policy,
    stress_map,
)
from lab.sim import World
from lab.ui.app import LabApp
from tests.ui.helpers import make_server, wait_for


def engine(repeats: int) -> dict[str, list[float]]:
    policy = load_policy(shipped_policy("default").path)
    kwargs = checkpoint_config(shipped_policy("default").path).env_kwargs()
    world = World.preset("cluttered")
    grid = GridSpec(nx=24, ny=25, headings=4)
    goal, start = {"x": 1.0, "y": 1.0}, {"x": -1.0, "y": 0.0, "yaw": 0.0}
    stress_map(policy, world, goal, kwargs, grid)  # warm-up (numba, torch)
    out: dict[str, list[float]] = {"stress_map_s": [], "goal_map_s": []}
    for _ in range(repeats):
        out["stress_map_s"].append(stress_map(policy, world, goal, kwargs, grid).wall_s)
        out["goal_map_s"].append(goal_map(policy, world, start, kwargs, grid).wall_s)
    return out


def edit_to_map(repeats: int) -> list[float]:
    server = make_server()
    app = LabApp(server, World.preset("cluttered"), runs_dir=Path(tempfile.mkdtemp()) / "runs")
    app.doc.set_random_start_goal(False)
    app.start(play=True)
    latencies = []
    try:
        panel = app.stress
        panel.mode.value = "Starts → goal"
        wait_for(lambda: panel.maps_drawn >= 1, 120, "the first map")
        for k in range(repeats):
            drawn = panel.maps_drawn
            edited = time.monotonic()
            app.doc.place("obstacle:2", -0.2 + 0.15 * (k % 2), -0.5, 0.0)
            wait_for(lambda d=drawn: panel.maps_drawn > d, 60, "the map after the edit")
            latencies.append(panel.computed_at - edited)
    finally:
        app.close()
        server.stop()
    return latencies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    result = engine(args.repeats) | {"edit_to_map_s": edit_to_map(args.repeats)}
    result["load_average_1min"] = [os.getloadavg()[0]]
    if args.json:
        print(json.dumps(result, indent=2))
    for name, values in result.items():
        low, mid, high = min(values), statistics.median(values), max(values)
        print(f"{name}: median {mid:.2f} (min {low:.2f}, max {high:.2f})")


if __name__ == "__main__":
    main()
