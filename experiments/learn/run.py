"""Time to competence, side by side: the committed `lab bench learn` runs, and the Train tab's
expected times (lab/server/recipes/expected.json) taken from them.

    .venv/bin/python -m experiments.learn.run                    # every benchmark below
    .venv/bin/python -m experiments.learn.run --only cluttered   # one of them

Each benchmark is one `lab bench learn` call (learners one after another in one process, so
their ratios come from one machine state); its JSON and plot go to results/<name>.json|png,
with the command and the machine's load before and after in the JSON's "meta".
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from lab.server.bench_learn import plot_learning, run_learn_benchmark
from lab.server.recipes import ALGOS, DEFAULT_ALGO, EXPECTED_FILE
from lab.server.recipes import __file__ as recipes_init

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
EDITED = HERE / "worlds" / "cluttered_edited.json"

BENCHMARKS = {
    # the headline: the default recipe (SAC) against SB3's PPO, the best SB3 peer, on the
    # thesis's obstacle world (lab's PPO recipe and SB3's SAC, both far behind, are in the
    # README's earlier runs: `--learners` in `lab bench learn` runs them)
    "cluttered": {"world": "cluttered", "budget_s": 60.0, "eval_every_s": 2.0,
                  "learners": ("lab", "sb3-ppo")},
    # a new layout every episode, scored on the 100 held-out layouts
    "random": {"world": "random", "budget_s": 90.0, "eval_every_s": 3.0,
               "learners": ("lab", "sb3-ppo")},
    # from the shipped policy (SAC) to an edited world
    "warm_start": {"world": str(EDITED), "budget_s": 30.0, "eval_every_s": 1.0,
                   "learners": ("lab-sac",), "init_from": "default"},
}  # fmt: skip


def run(name: str, seeds: int) -> dict:
    spec = dict(BENCHMARKS[name])
    load_before = os.getloadavg()
    t0 = time.time()
    result = run_learn_benchmark(seeds=seeds, **spec)
    result["meta"] = {
        "benchmark": name,
        "command": f".venv/bin/python -m experiments.learn.run --only {name} --seeds {seeds}",
        "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in spec.items()},
        "wall_s": round(time.time() - t0, 1),
        "loadavg_before": [round(x, 2) for x in load_before],
        "loadavg_after": [round(x, 2) for x in os.getloadavg()],
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
    plot_learning(result, RESULTS / f"{name}.png")
    return result


def write_expected(cluttered: dict) -> Path:
    """The Train tab's "expected time to 90 %" per recipe, from the cluttered benchmark; a
    recipe this run did not train keeps the entry an earlier run measured (its "source")."""
    out = Path(recipes_init).parent / EXPECTED_FILE
    earlier = json.loads(out.read_text())["recipes"] if out.is_file() else {}
    source = f"experiments/learn/results/cluttered.json ({time.strftime('%Y-%m-%d')})"
    recipes = {}
    for s in cluttered["summary"]:
        learner = s["learner"]
        algo = DEFAULT_ALGO if learner == "lab" else learner.removeprefix("lab-")
        if algo in ALGOS and (learner == "lab" or learner.startswith("lab-")):
            entry = {k: v for k, v in s.items() if k != "learner"}
            recipes.setdefault(algo, {**entry, "source": source})
    for algo, entry in earlier.items():
        recipes.setdefault(algo, entry)
    out.write_text(json.dumps({"recipes": recipes}, indent=1) + "\n")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(BENCHMARKS), action="append")
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    for name in args.only or list(BENCHMARKS):
        result = run(name, args.seeds)
        if name == "cluttered":
            print(f"wrote {write_expected(result)}")
        print(f"{name}: {json.dumps(result['summary'])}")


if __name__ == "__main__":
    main()
