"""`lab bench sim | train | learn | serve`: the benchmark subcommands of the `lab` command line
(lab.cli), in their own module since there are four of them. Each prints a table, or JSON with
``--json``; the engine runs them (lab.server.bench_*, lab.sim.benchmark, lab.ui.bench_serve)."""

from __future__ import annotations

import argparse
import json


def add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark and print its results")
    which = p.add_subparsers(dest="bench", required=True)
    sim = which.add_parser("sim", help="batched simulator env-steps/s against a per-env reference")
    sim.add_argument("--json", action="store_true", help="print JSON instead of a table")
    sim.add_argument("--seconds", type=float, default=1.0, help="time per case (default 1.0)")
    train = which.add_parser("train", help="SAC/TD3 training steps/s against Stable-Baselines3")
    train.add_argument("--json", action="store_true", help="print JSON instead of a table")
    train.add_argument(
        "--steps", type=int, help="timed steps per case (default 1000; with --seeds: 300 per seed)"
    )
    train.add_argument("--seeds", type=int, help="S seeds: one batched learner against S lab "
                       "and S Stable-Baselines3 processes (aggregate steps/s)")  # fmt: skip
    train.add_argument("--bf16", action="store_true",
                       help="with --seeds: lab's updates in bfloat16 (SB3: float32)")  # fmt: skip
    train.add_argument("--threads", default="1", help="with --seeds: "
                       "the batched learner's threads, e.g. 1,2 (default 1)")  # fmt: skip
    learn = which.add_parser(
        "learn", help="time to competence: held-out success against training wall-clock"
    )
    learn.add_argument("--world", default="cluttered", help="cluttered, random or a world file")
    learn.add_argument("--seeds", type=int, default=5, help="seeds per learner (default 5)")
    learn.add_argument(
        "--learners",
        default="lab,sb3-ppo,sb3-sac",
        help="comma-separated: lab, lab-ppo, lab-sac, lab-td3, lab-ddpg, lab:<file.toml>, "
        "sb3-ppo, sb3-sac (default lab,sb3-ppo,sb3-sac)",
    )
    learn.add_argument("--budget-s", type=float, default=120.0,
                       help="training seconds per learner and seed (default 120)")  # fmt: skip
    learn.add_argument("--eval-every-s", type=float,
                       help="training seconds between evaluations (default budget/30)")  # fmt: skip
    learn.add_argument("--init-from", help="warm-start the lab learners from this policy")
    learn.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    learn.add_argument("--plot", help="also write the success-vs-seconds plot to this PNG")
    learn.add_argument("--json", action="store_true", help="print JSON instead of a table")
    serve = which.add_parser("serve", help="the lab's playback rate and control latency "
                             "with N pages connected while a run trains")  # fmt: skip
    serve.add_argument("--clients", type=int, default=8, help="pages to connect (default 8)")
    serve.add_argument("--seconds", type=float, default=20.0, help="time measured (default 20)")
    serve.add_argument("--json", action="store_true", help="print JSON instead of a summary")


def thread_counts(text: str) -> tuple[int, ...]:
    """``--threads``: comma-separated thread counts ("1,2")."""
    try:
        return tuple(int(t) for t in text.split(","))
    except ValueError:
        raise ValueError(f"--threads: comma-separated integers, got {text!r}") from None


def run_bench(args: argparse.Namespace) -> int:
    if args.bench == "sim":
        from lab.sim.benchmark import format_table, run_sim_benchmark

        rows = run_sim_benchmark(seconds=args.seconds)
        print(json.dumps(rows, indent=2) if args.json else format_table(rows))
        return 0
    if args.bench == "train" and args.seeds is not None:
        from lab.server import bench_seeds

        threads = thread_counts(args.threads)
        rows = bench_seeds.run_seeds_benchmark(seeds=args.seeds, steps=args.steps or 300,
                                               bf16=args.bf16, threads=threads)  # fmt: skip
        print(json.dumps(rows, indent=2) if args.json else bench_seeds.format_table(rows))
        return 0
    if args.bench == "train":
        if args.bf16:
            raise ValueError("--bf16: goes with --seeds (lab bench train measures both precisions)")
        if args.threads != "1":
            raise ValueError("--threads: goes with --seeds (the batched learner's threads)")
        from lab.server.bench_train import format_table, run_train_benchmark

        rows = run_train_benchmark(steps=args.steps or 1000)
        print(json.dumps(rows, indent=2) if args.json else format_table(rows))
        return 0
    if args.bench == "learn":
        from lab.server import bench_learn as bench

        result = bench.run_learn_benchmark(
            world=args.world, seeds=args.seeds, learners=bench.parse_learners(args.learners),
            budget_s=args.budget_s, eval_every_s=args.eval_every_s, init_from=args.init_from,
            seed0=args.seed,
        )  # fmt: skip
        if args.plot:
            bench.plot_learning(result, args.plot)
        print(json.dumps(result, indent=2) if args.json else bench.format_table(result))
        return 0
    if args.bench == "serve":
        from lab.ui.bench_serve import format_table, run_serve_benchmark

        result = run_serve_benchmark(clients=args.clients, seconds=args.seconds)
        print(json.dumps(result, indent=2) if args.json else format_table(result))
        return 0
    raise ValueError(f"unknown benchmark {args.bench!r}")
