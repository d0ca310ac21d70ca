"""The run's metric tables (episodes.csv, evals.csv, train.csv): buffered appends, atomic rewrites,
and incremental reading.

Writers buffer rows and append them, formatted by pandas, in one `write` at flush points (never
per training step). Readers only consume complete lines: a row being written stays invisible.
A resume drops rows past the checkpoint with an atomic rewrite (`truncate_after`).

Readers validate every row against `RULES` (type and range per known column; any other column,
a logged loss, must be a number or empty; ``outcome`` one of `OUTCOMES`) and skip a row that
breaks one — a junk line appended by hand, a torn edit — with a warning naming the file, the
column and the value, so that no reader (``lab runs``, the UI's curves, best.pt's ranking)
reports a success rate of 3.0.
"""

from __future__ import annotations

import io
import logging
import math
import os
import warnings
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

log = logging.getLogger(__name__)

_INF = math.inf
#: column -> (integer, low, high, required): the values a metric file may hold. Rates and the
#: navigation metrics may be empty (NaN: a Gymnasium env has none).
RULES: dict[str, tuple[bool, float, float, bool]] = {
    "step": (True, 0, _INF, True),
    "env": (True, 0, _INF, True),
    "return": (False, -_INF, _INF, True),
    "length": (True, 0, _INF, True),
    "episodes": (True, 1, _INF, True),
    "success_rate": (False, 0.0, 1.0, False),
    "collision_rate": (False, 0.0, 1.0, False),
    "timeout_rate": (False, 0.0, 1.0, False),
    "spl": (False, 0.0, 1.0, False),
    "mean_return": (False, -_INF, _INF, True),
    "mean_time_to_goal_s": (False, 0.0, _INF, False),
    "spins": (True, 0, _INF, False),
    "time_s": (False, 0.0, _INF, True),
    "steps_per_s": (False, 0.0, _INF, True),
}
OUTCOMES = ("goal", "collision", "timeout", "terminated")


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
        return valid_rows(self.path, self._header + chunk)

    def _restart(self) -> None:
        self.rewound = True
        self._header, self._offset, self._inode = None, 0, None


def valid_rows(path: Path, data: bytes) -> pd.DataFrame:
    """The rows of CSV ``data`` (header first) that keep `RULES`, numeric columns as numbers;
    the others are skipped with one warning naming ``path``, the first bad column and value."""
    with warnings.catch_warnings(record=True) as caught:  # a line with too many fields
        warnings.simplefilter("always", pd.errors.ParserWarning)
        frame = pd.read_csv(io.BytesIO(data), dtype=str, keep_default_na=False, on_bad_lines="warn")
    long_lines = [str(w.message).strip() for w in caught if w.category is pd.errors.ParserWarning]
    bad = [line.splitlines()[0] for line in long_lines]
    keep = pd.Series(True, index=frame.index)
    out: dict[str, pd.Series] = {}
    for col in frame.columns:
        text = frame[col].str.strip()
        if col == "outcome":
            ok = text.isin(OUTCOMES)
            out[col] = text
        else:
            values = pd.to_numeric(text, errors="coerce")
            integer, low, high, required = RULES.get(col, (False, -_INF, _INF, False))
            empty = text == ""
            ok = values.notna() & (values >= low) & (values <= high)
            if integer:
                ok &= values == values.round()
            if not required:
                ok |= empty
            out[col] = values
        for i in frame.index[keep & ~ok][:1]:
            bad.append(f"{col} = {frame[col][i]!r}")
        keep &= ok
    if bad:
        skipped = int((~keep).sum()) + len(long_lines)
        log.warning("%s: skipped %d malformed row(s) (first: %s)", path, skipped, bad[0])
    result = pd.DataFrame(out, columns=list(frame.columns))[keep].reset_index(drop=True)
    for col, (integer, *_rest) in RULES.items():
        if integer and col in result and result[col].notna().all():
            result[col] = result[col].astype("int64")
    return result
