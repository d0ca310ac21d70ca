"""How far can batching seeds go? The matrix-multiply ceiling of `lab bench train --seeds`.

    .venv/bin/python -m experiments.throughput.matmul_ceiling \\
        > experiments/throughput/matmul_ceiling.json

A batched learner (issue 18) removes per-update overhead: the Python, the op dispatch, the env
step of S separate processes. It cannot remove arithmetic: S seeds multiply S sets of matrices
whether one process or S do it. So if a lone run spends a fraction f of its time in matrix
multiplies, S batched seeds can be at most 1/f times faster than S lone runs on the same cores —
and that only if the batched multiplies are no slower per seed than the lone ones, and the
batched learner spends nothing at all outside them.

For SAC and TD3 at the benchmark's two network sizes this measures, on one thread, with the
settings of `lab.server.bench_seeds` (batch 256, one update per env step, one env per seed):

* ``lab_step_ms``: one lone lab run's time per env step (best of ``REPEATS``, no profiler);
* ``lab_matmul_ms``: the part of it spent in GEMM kernels (``aten::mm``/``addmm``/``bmm``/
  ``baddbmm`` self time under torch.profiler), and ``matmul_fraction`` = the ratio;
* ``batched_step_ms_per_seed``: one `~lab.algos.SeedGroup` of ``SEEDS`` seeds' time per seed
  per step, and ``batched_matmul_ms_per_seed`` the GEMM part of it;
* ``sb3_step_ms``: one lone Stable-Baselines3 run's time per env step.

Then the ceiling: ``ceiling_sps`` = cores × 1000 / batched_matmul_ms_per_seed, the aggregate
steps/s of a batched learner whose GEMMs alone ran, spread perfectly over every core; divided by
the rates `lab bench train --seeds` measured for S lab processes and S SB3 processes on the same
cores (``--bench``, its float32 rows), it bounds ``ratio_unbatched`` and ``ratio_sb3``
(``ceiling_ratio_unbatched``, ``ceiling_ratio_sb3``). The batched GEMMs are measured, not
assumed: if they were cheaper per seed than a lone run's, the ceiling would say so.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from torch.profiler import ProfilerActivity, profile

from lab.algos import SeedGroup
from lab.server.bench_seeds import ALGOS, ENV, HIDDEN
from lab.server.bench_train import WARMUP, _lab_trainer, _make_env, _sb3_trainer

SEEDS = 5
STEPS = 300  # env steps per timing (one update each)
REPEATS = 3
BENCH = Path(__file__).resolve().parent / "bench_seeds.json"
GEMM_OPS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm")


def _best_ms_per_step(train: Callable[[int], None]) -> float:
    """The fastest of REPEATS timings of ``STEPS`` steps, in ms per step."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        train(STEPS)
        times.append(time.perf_counter() - start)
    return 1e3 * min(times) / STEPS


def _gemm_ms_per_step(train: Callable[[int], None]) -> float:
    """GEMM kernels' self CPU time while training ``STEPS`` steps, in ms per step."""
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        train(STEPS)
    gemm_us = sum(e.self_cpu_time_total for e in prof.key_averages() if e.key in GEMM_OPS)
    return 1e-3 * gemm_us / STEPS


def _group_trainer(algo: str, hidden: tuple[int, ...]) -> Callable[[int], None]:
    """A SeedGroup of SEEDS seeds after warm-up, as `lab bench train --seeds` builds it."""
    seeds = list(range(SEEDS))
    envs = [gym.vector.SyncVectorEnv([lambda s=s: _make_env(ENV, s)]) for s in seeds]
    group = SeedGroup(
        algo, envs[0].single_observation_space, envs[0].single_action_space, seeds=seeds,
        hidden=hidden, batch_size=256, learning_starts=WARMUP,
    )  # fmt: skip
    group.learn(envs, WARMUP)
    done = [WARMUP]

    def train(n: int) -> None:
        done[0] += n
        group.learn(envs, done[0])

    return train


def measure(algo: str, hidden: tuple[int, ...]) -> dict[str, object]:
    """One row: the lone runs' step time and GEMM share, the group's, and the ceilings."""
    lab = _lab_trainer(algo, ENV, 0, bf16=False, hidden=hidden)
    lab_step = _best_ms_per_step(lab)
    lab_gemm = _gemm_ms_per_step(lab)
    group = _group_trainer(algo, hidden)
    group_step = _best_ms_per_step(group) / SEEDS
    group_gemm = _gemm_ms_per_step(group) / SEEDS
    sb3_step = _best_ms_per_step(_sb3_trainer(algo, ENV, 0, hidden=hidden))
    return {
        "algo": algo,
        "hidden": "x".join(map(str, hidden)),
        "seeds": SEEDS,
        "lab_step_ms": round(lab_step, 3),
        "lab_matmul_ms": round(lab_gemm, 3),
        "matmul_fraction": round(lab_gemm / lab_step, 3),
        "batched_step_ms_per_seed": round(group_step, 3),
        "batched_matmul_ms_per_seed": round(group_gemm, 3),
        "sb3_step_ms": round(sb3_step, 3),
    }


def with_ceiling(row: dict[str, Any], bench: list[dict[str, Any]], cores: int) -> dict[str, Any]:
    """``row`` with its ceiling against the benchmark's float32 row of the same case."""
    (base,) = [
        b for b in bench
        if (b["algo"], b["hidden"], b["seeds"]) == (row["algo"], row["hidden"], row["seeds"])
        and b.get("precision", "fp32") == "fp32" and b.get("threads", 1) == 1
    ]  # fmt: skip
    ceiling = cores * 1e3 / row["batched_matmul_ms_per_seed"]
    return {
        **row,
        "cores": cores,
        "ceiling_sps": round(ceiling, 1),
        "bench_lab_unbatched_sps": base["lab_unbatched_sps"],
        "bench_sb3_sps": base["sb3_sps"],
        "ceiling_ratio_unbatched": round(ceiling / base["lab_unbatched_sps"], 2),
        "ceiling_ratio_sb3": round(ceiling / base["sb3_sps"], 2),
    }


def _cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo), or the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bench", type=Path, default=BENCH, help="lab bench train --seeds JSON")
    parser.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    bench = json.loads(args.bench.read_text())
    torch.set_num_threads(1)
    load = os.getloadavg()[0]
    measured = [measure(algo, hidden) for algo in ALGOS for hidden in HIDDEN]
    rows = [with_ceiling(row, bench, args.cores) for row in measured]
    command = ".venv/bin/python -m experiments.throughput.matmul_ceiling  # on an idle machine"
    out = {"command": command, "cpu": _cpu_name(), "load_at_start": load, "threads": 1}
    json.dump({**out, "rows": rows}, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
