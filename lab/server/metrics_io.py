"""The run's metric tables (episodes.csv, evals.csv, train.csv): buffered appends, atomic rewrites,
and incremental reading.

Writers buffer rows and append them, formatted by pandas, in one `write` at flush points (never
per training step). Readers only consume complete lines: a row being written stays invisible.
A resume drops rows past the checkpoint with an atomic rewrite (`truncate_after`).
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any

import pandas as pd

from lab.server.fsio import atomic_write_bytes

EPISODE_COLUMNS = ["step", "env", "return", "length", "outcome"]
# What `lab eval --json` prints; an evals.csv row adds the step and the spin count.
EVAL_JSON_KEYS = (
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_return",
    "mean_time_to_goal_s",
)
EVAL_COLUMNS = ["step", *EVAL_JSON_KEYS, "spins"]
TRAIN_BASE_COLUMNS = ["step", "time_s", "steps_per_s"]


def eval_rank(row: dict[str, Any]) -> tuple[float, float]:
    """How evaluations compare for best.pt and `Run.best_eval`: success rate first, then mean
    return (higher is better); the earliest of equally ranked evaluations stays the best.

    A Gymnasium env's evaluations have no success rate (NaN, or None/empty once read back):
    it ranks as -inf, equal in all of them, so they rank by return — NaN would compare false
    with everything and freeze best.pt at the first evaluation."""
    success = row["success_rate"]
    success = -math.inf if success is None or math.isnan(success) else float(success)
    return success, float(row["mean_return"])


class CsvLog:
    """Append rows to a CSV file with a fixed header; `flush()` writes the buffered rows.

    New columns (e.g. a loss that first appears after warm-up) are added by `add_columns`,
    which rewrites the file atomically with empty cells for the earlier rows.
    """

    def __init__(self, path: str | Path, columns: list[str]) -> None:
        self.path = Path(path)
        self._rows: list[dict[str, Any]] = []
        existing = _read_header(self.path)
        if existing is None:
            atomic_write_bytes(self.path, (",".join(columns) + "\n").encode())
            existing = list(columns)
        self.columns = existing
        missing = [c for c in columns if c not in self.columns]
        if missing:
            self.add_columns(missing)

    def append(self, row: dict[str, Any]) -> None:
        """Buffer one row (keys not in the header must be added with `add_columns` first)."""
        self._rows.append(row)

    def add_columns(self, names: list[str]) -> None:
        """Extend the header; earlier rows get empty cells."""
        self.flush()
        lines = self.path.read_bytes().decode().splitlines(keepends=True)
        pad = "," * len(names)
        body = [line.rstrip("\n") + pad + "\n" for line in lines[1:] if line.endswith("\n")]
        self.columns = self.columns + list(names)
        atomic_write_bytes(self.path, (",".join(self.columns) + "\n" + "".join(body)).encode())

    def flush(self) -> None:
        """Write the buffered rows (formatted by pandas) in one append, so no reader sees half."""
        if not self._rows:
            return
        frame = pd.DataFrame.from_records(self._rows, columns=self.columns)
        self._rows.clear()
        data = frame.to_csv(header=False, index=False, lineterminator="\n")
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(data)


def _read_header(path: Path) -> list[str] | None:
    try:
        with open(path, encoding="utf-8") as f:
            line = f.readline()
    except FileNotFoundError:
        return None
    return line.rstrip("\n").split(",") if line.endswith("\n") else None


def truncate_after(path: str | Path, step: int) -> int:
    """Keep the header and complete rows with step <= `step`; return how many rows remain."""
    path = Path(path)
    if not path.exists():
        return 0
    lines = path.read_bytes().decode().splitlines(keepends=True)
    if not lines or not lines[0].endswith("\n"):
        path.unlink()
        return 0
    kept = [
        line
        for line in lines[1:]
        if line.endswith("\n")
        and line.split(",", 1)[0].isdigit()
        and int(line.split(",", 1)[0]) <= step
    ]
    atomic_write_bytes(path, (lines[0] + "".join(kept)).encode())
    return len(kept)


def read_table(path: str | Path, columns: list[str] | None = None) -> pd.DataFrame:
    """The whole table as a DataFrame (complete rows only); empty with `columns` if missing."""
    tail = MetricTail(path, columns)
    return tail.read()


class MetricTail:
    """Reads a growing CSV incrementally: each `read()` returns only rows added since the last.

    When the file was rewritten (a resume dropped rows, or a column was added) the next read
    starts over from the first row and sets `rewound`, so the caller replaces its copy.
    """

    def __init__(self, path: str | Path, columns: list[str] | None = None) -> None:
        self.path = Path(path)
        self.rewound = False
        self._columns = list(columns or [])
        self._header: bytes | None = None
        self._offset = 0
        self._inode: int | None = None

    def read(self) -> pd.DataFrame:
        """New complete rows as a DataFrame (possibly empty)."""
        self.rewound = False
        try:
            f = open(self.path, "rb")  # noqa: SIM115 - fstat the open file: a rename can't mix files
        except FileNotFoundError:
            if self._inode is not None:
                self._restart()
            return pd.DataFrame(columns=self._columns)
        with f:
            st = os.fstat(f.fileno())
            if st.st_ino != self._inode or st.st_size < self._offset:
                if self._inode is not None:
                    self.rewound = True
                self._header, self._offset, self._inode = None, 0, st.st_ino
            f.seek(self._offset)
            chunk = f.read()
        end = chunk.rfind(b"\n") + 1
        chunk = chunk[:end]
        self._offset += end
        if self._header is None:
            nl = chunk.find(b"\n") + 1
            if nl == 0:
                return pd.DataFrame(columns=self._columns)
            self._header, chunk = chunk[:nl], chunk[nl:]
            self._columns = self._header.decode().rstrip("\n").split(",")
        if not chunk:
            return pd.DataFrame(columns=self._columns)
        return pd.read_csv(io.BytesIO(self._header + chunk))

    def _restart(self) -> None:
        self.rewound = True
        self._header, self._offset, self._inode = None, 0, None
