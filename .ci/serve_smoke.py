"""`lab serve` smoke check for .ci/wheel-check: the installed lab's shipped policy drives.

    python .ci/serve_smoke.py http://127.0.0.1:PORT

Connects as a page would (tests/ui/wire.py's websocket client, loaded by file path so that
``lab`` stays the installed package's), waits for the Play tab to name the default shipped
policy, then for the "episode step" the Playback panel reports to advance, and for the robot
to reach a goal. Exits 0 when all of that happened, 1 (with what did not) otherwise.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
import time
from pathlib import Path

WIRE = Path(__file__).resolve().parents[1] / "tests" / "ui" / "wire.py"
STEP = re.compile(r"episode step (\d+)")
GOALS = re.compile(r"goal \*\*(\d+)\*\*")


def _wire():
    spec = importlib.util.spec_from_file_location("wire", WIRE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _read(page, pattern: re.Pattern) -> int | None:
    found = [m for t in page.texts() if (m := pattern.search(t))]
    return int(found[0].group(1)) if found else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url", help="the lab's address, as `lab serve` prints it")
    parser.add_argument("--policy", default="generalist.pt", help="the file that should drive")
    parser.add_argument("--timeout", type=float, default=90.0, help="seconds for each wait")
    args = parser.parse_args()
    wire = _wire()
    try:
        with wire.WireClient(args.url) as page:
            page.wait_for(
                lambda: page.shows(f"Driving: shipped policy · {args.policy}"),
                args.timeout,
                f"the Play tab to say the shipped policy {args.policy} drives",
            )
            page.wait_for(lambda: _read(page, STEP) is not None, args.timeout, "episode step")
            first, since = _read(page, STEP), time.monotonic()
            page.wait_for(
                lambda: (_read(page, STEP) or 0) > first, args.timeout, "episode steps to advance"
            )
            took = time.monotonic() - since
            print(f"episode step {first} -> {_read(page, STEP)} in {took:.1f} s")
            page.wait_for(lambda: (_read(page, GOALS) or 0) >= 1, args.timeout, "a goal reached")
            print(f"goals reached: {_read(page, GOALS)}")
    except AssertionError as err:
        print(f"serve smoke check failed: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
