"""`lab bench train --seeds S`: S seeds in one batched learner against S separate processes.

For SAC and TD3 at each network size, three ways to train S seeds of one experiment on this
machine's cores, each timed for ``steps`` env steps per seed after the same random warm-up
(`lab.server.bench_train`'s settings: batch 256, one update per env step, one env per seed):

* ``lab_batched_sps``: one process, one `~lab.algos.SeedGroup` of the S seeds, torch at
  ``threads`` threads (1, as every lab process, unless told: ``train.threads``; one row per
  thread count asked for, the baselines measured once for them);
* ``lab_unbatched_sps``: S lab processes at once, one seed each;
* ``sb3_sps``: S Stable-Baselines3 processes at once, one seed each.

Float32 unless ``bf16`` (both lab sides then update in bfloat16; SB3 stays float32).

Each is the *aggregate* rate: S · steps over the wall time from the common start (every
process warmed up and waiting at a barrier) to the last seed's end. ``ratio_sb3`` and
``ratio_unbatched`` are the batched rate over the other two. The processes share whatever
cores there are with whatever else runs: say the machine's load next to the numbers.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import queue
import time
from typing import Any

import gymnasium as gym
import torch

import lab.sim  # noqa: F401  (registers lab/MaplessNav-v0 for gym.make)
from lab.algos import SeedGroup
from lab.algos.devices import torch_threads
from lab.server.bench_train import WARMUP, _lab_trainer, _make_env, _sb3_trainer, require_sb3
from lab.server.config_sections import MAX_THREADS
from lab.server.errors import ParameterError

log = logging.getLogger(__name__)

ALGOS = ("sac", "td3")
HIDDEN = ((128, 128), (256, 256))  # the navigation recipes' size, and the papers'
ENV = "lab/MaplessNav-v0"


def _batched_sps(
    algo: str, env_id: str, hidden: tuple[int, ...], seeds: list[int], steps: int, bf16: bool,
    threads: int = 1,
) -> float:  # fmt: skip
    """Aggregate steps/s of one SeedGroup training ``seeds`` here at ``threads`` threads."""
    envs = [gym.vector.SyncVectorEnv([lambda s=s: _make_env(env_id, s)]) for s in seeds]
    space = envs[0]
    group = SeedGroup(
        algo, space.single_observation_space, space.single_action_space, seeds=seeds,
        hidden=hidden, batch_size=256, learning_starts=WARMUP, bf16=bf16,
    )  # fmt: skip
    with torch_threads(threads):
        group.learn(envs, WARMUP)
        start = time.perf_counter()
        group.learn(envs, WARMUP + steps)
        return len(seeds) * steps / (time.perf_counter() - start)


def _worker(
    kind: str, algo: str, env_id: str, hidden: tuple[int, ...], seed: int, steps: int,
    bf16: bool, barrier: Any, out: Any,
) -> None:  # fmt: skip
    """One seed in its own process: warm up, wait for the others, train ``steps``, report
    (start, end) on the shared clock."""
    torch.set_num_threads(1)
    if kind == "lab":
        train = _lab_trainer(algo, env_id, seed, bf16=bf16, hidden=hidden)
    else:
        train = _sb3_trainer(algo, env_id, seed, hidden=hidden)
    barrier.wait()
    start = time.time()
    train(steps)
    out.put((start, time.time()))


def _parallel_sps(
    kind: str,
    algo: str,
    env_id: str,
    hidden: tuple[int, ...],
    seeds: list[int],
    steps: int,
    bf16: bool = False,
) -> float:
    """Aggregate steps/s of one process per seed (``kind`` "lab" or "sb3"), all at once."""
    ctx = mp.get_context("spawn")
    barrier, out = ctx.Barrier(len(seeds)), ctx.Queue()
    procs = [
        ctx.Process(target=_worker, args=(kind, algo, env_id, hidden, s, steps, bf16, barrier, out))
        for s in seeds
    ]
    for p in procs:
        p.start()
    spans: list[tuple[float, float]] = []
    try:
        while len(spans) < len(procs):
            try:
                spans.append(out.get(timeout=1.0))
            except queue.Empty:
                dead = [p.exitcode for p in procs if p.exitcode not in (None, 0)]
                if dead:
                    msg = f"bench worker ({kind}) exited with code {dead[0]}"
                    raise RuntimeError(msg) from None
    finally:
        for p in procs:
            if spans and len(spans) == len(procs):
                p.join()
            else:
                p.kill()
                p.join()
    wall = max(e for _, e in spans) - min(s for s, _ in spans)
    return len(seeds) * steps / wall


def run_seeds_benchmark(
    seeds: int = 5,
    steps: int = 300,
    algos: tuple[str, ...] = ALGOS,
    hiddens: tuple[tuple[int, ...], ...] = HIDDEN,
    env_id: str = ENV,
    seed: int = 0,
    bf16: bool = False,
    threads: tuple[int, ...] = (1,),
) -> list[dict[str, Any]]:
    """One row per (algo, hidden, thread count): the three aggregate rates and the batched
    one's ratios. ``bf16``: both lab sides update in bfloat16 (``precision`` in the row; SB3 is
    float32). ``threads``: the batched learner's torch threads (``threads`` in the row); the
    S-process baselines use one each, as they would side by side."""
    if seeds < 1:
        raise ParameterError("seeds", f"must be >= 1, got {seeds}")
    if steps < 1:
        raise ParameterError("steps", f"must be >= 1, got {steps}")
    if not threads or not all(1 <= t <= MAX_THREADS for t in threads):
        raise ParameterError("threads", f"each must be in 1..{MAX_THREADS}, got {list(threads)}")
    require_sb3()
    torch.set_num_threads(1)
    seed_list = list(range(seed, seed + seeds))
    rows = []
    for algo in algos:
        for hidden in hiddens:
            rates = {t: _batched_sps(algo, env_id, hidden, seed_list, steps, bf16, t)
                     for t in threads}  # fmt: skip
            unbatched = _parallel_sps("lab", algo, env_id, hidden, seed_list, steps, bf16)
            sb3 = _parallel_sps("sb3", algo, env_id, hidden, seed_list, steps)
            for t, batched in rates.items():
                rows.append(
                    {
                        "algo": algo,
                        "env": env_id,
                        "hidden": "x".join(map(str, hidden)),
                        "seeds": seeds,
                        "lab_batched_sps": round(batched, 1),
                        "lab_unbatched_sps": round(unbatched, 1),
                        "sb3_sps": round(sb3, 1),
                        "ratio_sb3": round(batched / sb3, 2),
                        "ratio_unbatched": round(batched / unbatched, 2),
                        "precision": "bf16" if bf16 else "fp32",
                        "threads": t,
                    }
                )
                log.info("%s %s x%d (%d threads): batched %.0f, unbatched %.0f, sb3 %.0f steps/s",
                         algo, rows[-1]["hidden"], seeds, t, batched, unbatched, sb3)  # fmt: skip
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """A fixed-width text table of the rows."""
    head = f"{'algo':<6}{'hidden':<9}{'seeds':>6}{'threads':>8}{'batched':>10}{'unbatched':>11}"
    lines = [head + f"{'sb3':>9}{'/sb3':>7}{'/unb':>7}"]
    for r in rows:
        lines.append(
            f"{r['algo']:<6}{r['hidden']:<9}{r['seeds']:>6}{r['threads']:>8}{r['lab_batched_sps']:>10.1f}"
            f"{r['lab_unbatched_sps']:>11.1f}{r['sb3_sps']:>9.1f}"
            f"{r['ratio_sb3']:>7.2f}{r['ratio_unbatched']:>7.2f}"
        )
    return "\n".join(lines)
