"""`lab` — the command line. Thin: it parses arguments and calls the engine.

Each subcommand is a pair of functions: ``_add_<name>(subparsers)`` declares its arguments and
``_run_<name>(args)`` calls into the package (the benchmarks' pair is in ``lab.cli_bench``).
Errors the user can fix (bad paths, bad configs, bad flags) are raised as
``ValueError``/``FileNotFoundError`` by the engine and printed as one clear line with exit code
2, never as a bare traceback; so is any other ``OSError`` (a full disk during training: the
run's status says "failed", the message says why). The engine names a bad argument by its
parameter (``lab.server.errors.ParameterError``); ``lab.cli_errors`` turns that name into the
flag the user typed.

`lab train` and `lab tune` treat SIGTERM (``kill``, a scheduler's stop) like Ctrl-C
(:mod:`lab.server.signals`): the run is marked "interrupted" with its metric files flushed (a
tuning trial is marked failed, in every worker process), the command exits with 128 + 15, and
``lab train --resume`` / the same ``lab tune`` command continue as after Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
from collections.abc import Callable, Sequence

from lab.cli_bench import add_bench, run_bench
from lab.cli_errors import user_message

POLICY_HELP = (
    "checkpoint .pt, planner file .toml, run folder or id (its best), or shipped policy name "
    "(lab policies: the networks and DWA)"
)


def _add_tune(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="search hyper-parameters and reward weights with Optuna")
    p.add_argument(
        "experiment",
        nargs="?",
        metavar="EXPERIMENT",
        help="experiment TOML (its [search] table, if any)",
    )
    p.add_argument("--trials", type=int, default=20, help="trials this command runs (default 20)")
    p.add_argument("--study", help="study name (default: the experiment's name or file stem)")
    p.add_argument("--storage", help="Optuna storage URL (default: a SQLite file in runs/)")
    p.add_argument("--sampler", default="tpe", choices=["tpe", "random", "cmaes"])
    p.add_argument("--pruner", default="median", choices=["median", "halving", "none"])
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--timeout", type=float, help="start no trial after S seconds")
    p.add_argument("--seed", type=int, help="base seed (default: the experiment's train.seed)")
    p.add_argument(
        "--objective",
        help="metric: success_rate (default; mean_return for a Gymnasium env), spl, "
        "mean_return, collision_rate, timeout_rate, time_to_success (training seconds to "
        "train.stop_at_success, default 0.9)",
    )
    p.add_argument("--startup-trials", type=int, default=5, help="random trials before TPE/pruning")
    p.add_argument("--runs-dir", default="runs", help="where trial run folders go")
    p.add_argument(
        "--report", action="store_true", help="print the study's results, write best.toml"
    )
    p.add_argument("--top", type=int, default=10, help="best trials to list with --report")
    p.add_argument("-o", "--output", default="best.toml", help="where --report writes best.toml")


def _run_tune(args: argparse.Namespace) -> int:
    from lab.server import tune as t

    if args.storage is None:  # the default lives in lab.server.tune, too slow to import for --help
        args.storage = t.DEFAULT_STORAGE
    if args.report:
        study = args.study or (
            args.experiment and t.load_experiment(args.experiment).default_study_name
        )
        if not study:
            raise ValueError("--report needs --study NAME (or the experiment file)")
        report = t.study_report(study, args.storage, top=args.top)
        print(report.format())
        if report.best.empty:
            return 1
        print(f"\nwrote {t.write_best_config(study, args.storage, args.output)}")
        return 0
    if args.experiment is None:
        raise ValueError("give an experiment file (or --report --study NAME)")
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    from lab.server.signals import sigterm_interrupts

    logging.getLogger("optuna").setLevel(logging.WARNING)  # the bar shows what Optuna would log
    fields = t.TuneSettings.__dataclass_fields__
    settings = t.TuneSettings(**{k: v for k, v in vars(args).items() if k in fields})
    bars: list[tqdm] = []  # made on the first report, so that config errors come out alone

    def show(p: t.StudyProgress) -> None:
        if not bars:
            bars.append(tqdm(total=p.target, unit="trial", desc=f"tune {p.study}"))
        best = "-" if p.best_value is None else f"{p.best_value:.4g}"
        eta = "?" if p.eta_s is None else t.format_duration(p.eta_s)
        bars[0].n = p.done
        bars[0].set_postfix_str(f"pruned {p.pruned} failed {p.failed} best {best} ETA {eta}")

    try:
        with sigterm_interrupts() as sigterm, logging_redirect_tqdm():
            final = t.tune(settings, on_progress=show, sigterm=sigterm)
    finally:
        for bar in bars:
            bar.close()
    print(f"study {final.study!r}: {final.summary()}")
    print(f"results: lab tune --report --study {final.study} --storage {settings.storage}")
    return 0 if final.complete + final.pruned else 1


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train runs from an experiment file (or resume one)")
    p.add_argument("experiment", nargs="?", metavar="EXPERIMENT", help="experiment TOML file")
    p.add_argument("--world", help="no experiment file: train the default recipe on this world "
                   "(a preset or a world JSON file)")  # fmt: skip
    p.add_argument("--algo", help="with --world: that algorithm's recipe (default: the lab's "
                   "default recipe)")  # fmt: skip
    p.add_argument("--seeds", type=int, default=1, help="N runs, seeds seed..seed+N-1 (default 1)")
    p.add_argument("--batched", action="store_true", help="train the seeds together in one "
                   "batched learner (any algorithm; sets train.batched_seeds)")  # fmt: skip
    p.add_argument("--name", help="run/group name (default: the experiment's name or file stem)")
    p.add_argument("--resume", metavar="RUN", help="continue a run (folder, id or group)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set algo.learning_rate=1e-3")  # fmt: skip
    p.add_argument("--jobs", type=int, default=1, help="train seeds in K parallel workers")
    p.add_argument("--runs-dir", default="runs", help="where run folders go (default runs/)")


def _run_train(args: argparse.Namespace) -> int:
    from lab.server.console import train_cli
    from lab.server.signals import sigterm_interrupts

    with sigterm_interrupts():
        results = train_cli(args.experiment, seeds=args.seeds, name=args.name,
                            resume=args.resume, runs_dir=args.runs_dir, jobs=args.jobs,
                            overrides=args.set, world=args.world, algo=args.algo,
                            batched=args.batched)  # fmt: skip
    for r in results:
        print(f"{r['run']}: {r['status']} at step {r['step']}, {_best(r)} ({r['path']})")
    return 0 if all(r["status"] == "finished" for r in results) else 1


def _best(result: dict) -> str:
    """The best evaluation of a `lab train` result: its success rate, or for a Gymnasium env
    (no success rate, NaN) its mean return."""
    success = result["best_success_rate"]
    if success is None:
        return "best success -"
    if math.isnan(success):
        return f"best return {result['best_mean_return']:.4g}"
    return f"best success {success:.3f}"


def _add_eval(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="evaluate a checkpoint's deterministic policy")
    p.add_argument("--policy", required=True, help=POLICY_HELP)
    p.add_argument("--world", action="append", help="preset, world JSON or folder (repeatable)")
    p.add_argument("--eval-set", help="a named held-out set instead of --world: its worlds and "
                   "settings (random, empty, cluttered, escape, moving, rooms, large, "
                   "lidar_noise, speed_error; docs/INTERFACES.md)")  # fmt: skip
    p.add_argument("--lidar-noise", type=float, help="LiDAR range noise std in m (0..1)")
    p.add_argument(
        "--speed-error", type=float, help="speed error e: driven v, omega = command x U[1-e, 1+e]"
    )
    p.add_argument("--episodes", type=int, default=100, help="episodes (default 100)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")
    p.add_argument("--num-envs", type=int, default=32, help="episodes side by side (default 32)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--runs-dir", default="runs", help="where run ids are looked up (default runs/)")
    p.add_argument(
        "--device", help='where the policy runs: "auto", "cpu", "cuda" or "cuda:N" (default cpu)'
    )


def _run_eval(args: argparse.Namespace) -> int:
    from lab.server.console import eval_cli

    metrics = eval_cli(args.policy, worlds=args.world, episodes=args.episodes, seed=args.seed,
                       num_envs=args.num_envs, runs_dir=args.runs_dir, device=args.device,
                       eval_set=args.eval_set, lidar_noise=args.lidar_noise,
                       speed_error=args.speed_error)  # fmt: skip
    if args.json:
        print(json.dumps(metrics))
    else:
        for key, value in metrics.items():
            print(f"{key:>20}: {value if value is None else round(value, 4)}")
    return 0


def _add_runs(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("runs", help="list runs with status and best success rate")
    p.add_argument("--runs-dir", default="runs", help="where run folders are (default runs/)")


def _run_runs(args: argparse.Namespace) -> int:
    from lab.server.console import runs_table

    table = runs_table(args.runs_dir)
    print(table.to_string(index=False) if not table.empty else f"no runs in {args.runs_dir}/")
    return 0


def _add_plot(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot return and success-rate curves of runs or groups")
    p.add_argument("runs", nargs="+", help="run folders, run ids or group names")
    p.add_argument("-o", "--output", default="curves.png", help="PNG file (default curves.png)")
    p.add_argument("--runs-dir", default="runs", help="where run folders are (default runs/)")


def _run_plot(args: argparse.Namespace) -> int:
    from lab.server import plot_runs

    print(plot_runs(args.runs, args.output, runs_dir=args.runs_dir))
    return 0


def _add_export(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a policy's deterministic actor as ONNX")
    p.add_argument("policy", help=POLICY_HELP)
    p.add_argument("-o", "--output", required=True, help="ONNX file to write")
    p.add_argument("--runs-dir", default="runs", help="where run ids are looked up (default runs/)")
    p.add_argument(
        "--raw-io",
        action="store_true",
        help="sensor units in and out: LiDAR ranges (m), goal in the robot frame (m) and the "
        "previous command in; (v m/s, omega rad/s) out (navigation policies)",
    )


def _run_export(args: argparse.Namespace) -> int:
    from lab.server import export_onnx, resolve_policy

    print(export_onnx(resolve_policy(args.policy, args.runs_dir), args.output, raw_io=args.raw_io))
    return 0


def _add_policies(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("policies", help="list the shipped policies (names for --policy)")
    p.add_argument("--json", action="store_true", help="print the catalogue as JSON")


def _run_policies(args: argparse.Namespace) -> int:
    if args.json:
        from lab.server import shipped_policies

        print(json.dumps([p.to_dict() for p in shipped_policies()], indent=2))
        return 0
    from lab.server.console import policies_table

    print(policies_table())
    return 0


def _add_serve(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="start the browser lab (viser) on a shipped policy")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; next free if taken)")
    p.add_argument("--world", default="cluttered", help="preset name or world JSON file")
    p.add_argument("--runs", default="runs", help="runs folder (default runs/)")
    p.add_argument("--token", help="token the browser must present (default: a random one "
                   "off loopback, none on it); the printed URL carries it")  # fmt: skip


def _run_serve(args: argparse.Namespace) -> int:
    from lab.ui import serve

    serve(
        args.host,
        args.port,
        args.world,
        args.runs,
        announce=lambda url: print(f"Mapless Lab: open {url}  (Ctrl-C stops)", flush=True),
        token=args.token,
    )
    return 0


def _add_render(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="write a GIF of a policy driving (no browser)")
    p.add_argument("policy", help=POLICY_HELP)
    p.add_argument("-o", "--output", required=True, help="GIF file to write")
    p.add_argument("--world", help="preset, world JSON or folder (default: the training world)")
    p.add_argument("--eval-set", help="a named held-out set instead of --world (as lab eval)")
    p.add_argument("--episodes", type=int, default=1, help="episodes, one after another")
    p.add_argument("--seed", type=int, default=0, help="episode seed, as in lab eval")
    p.add_argument("--first", type=int, default=0, help="start at episode N of the seeded "
                   "stream (lab eval's episode N; default 0)")  # fmt: skip
    p.add_argument("--every", type=int, default=2, help="keep every n-th step as a frame")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    p.add_argument("--runs-dir", default="runs", help="where run ids are looked up (default runs/)")


def _run_render(args: argparse.Namespace) -> int:
    from lab.server import resolve_policy
    from lab.server.render import render_episodes

    checkpoint = resolve_policy(args.policy, args.runs_dir)
    done = render_episodes(checkpoint, args.output, world=args.world, episodes=args.episodes,
                           seed=args.seed, every=args.every, speed=args.speed,
                           eval_set=args.eval_set, first=args.first)  # fmt: skip
    for ep in done:
        print(f"seed {ep.seed}: {ep.outcome} after {ep.steps} steps")
    print(args.output)
    return 0


COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "bench": (add_bench, run_bench),
    "tune": (_add_tune, _run_tune),
    "train": (_add_train, _run_train),
    "eval": (_add_eval, _run_eval),
    "runs": (_add_runs, _run_runs),
    "plot": (_add_plot, _run_plot),
    "export": (_add_export, _run_export),
    "render": (_add_render, _run_render),
    "policies": (_add_policies, _run_policies),
    "serve": (_add_serve, _run_serve),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lab", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log at DEBUG level")
    sub = parser.add_subparsers(dest="command", required=True)
    for add, _ in COMMANDS.values():
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    _, run = COMMANDS[args.command]
    try:
        return run(args)
    except (ValueError, OSError) as err:  # OSError: a missing file, a full disk, a refused port
        print(f"lab {args.command}: error: {user_message(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:
        from lab.server.signals import Terminated

        return 128 + signal.SIGTERM if isinstance(stop, Terminated) else 130


if __name__ == "__main__":
    sys.exit(main())
