"""`lab` — the command line. Thin: it parses arguments and calls the engine.

Each subcommand is a pair of functions: ``_add_<name>(subparsers)`` declares its arguments and
``_run_<name>(args)`` calls into the package. Errors the user can fix (bad paths, bad configs,
bad flags) are raised as ``ValueError``/``FileNotFoundError`` by the engine and printed as one
clear line with exit code 2, never as a bare traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark and print its results")
    which = p.add_subparsers(dest="bench", required=True)
    sim = which.add_parser("sim", help="batched simulator env-steps/s against a per-env reference")
    sim.add_argument("--json", action="store_true", help="print JSON instead of a table")
    sim.add_argument("--seconds", type=float, default=1.0, help="time per case (default 1.0)")


def _run_bench(args: argparse.Namespace) -> int:
    if args.bench == "sim":
        from lab.sim.benchmark import format_table, run_sim_benchmark

        rows = run_sim_benchmark(seconds=args.seconds)
        print(json.dumps(rows, indent=2) if args.json else format_table(rows))
        return 0
    raise ValueError(f"unknown benchmark {args.bench!r}")


COMMANDS: dict[str, tuple[Callable, Callable]] = {
    "bench": (_add_bench, _run_bench),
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
    except (ValueError, FileNotFoundError, NotADirectoryError, PermissionError) as err:
        print(f"lab {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
