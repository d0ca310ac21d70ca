"""Metric tables: buffered appends, incremental reads of complete rows only, atomic truncation."""

from __future__ import annotations

from lab.server import MetricTail
from lab.server.metrics_io import CsvLog, read_table, truncate_after


def test_tail_returns_only_new_complete_rows(tmp_path):
    path = tmp_path / "t.csv"
    log = CsvLog(path, ["step", "value"])
    tail = MetricTail(path)
    assert tail.read().empty
    log.append({"step": 1, "value": 0.5})
    assert tail.read().empty  # buffered, not yet flushed
    log.flush()
    assert tail.read().to_dict("records") == [{"step": 1, "value": 0.5}]
    with open(path, "a") as f:
        f.write("2,0.7\n3,0.")  # a row being written: invisible until its newline
    assert tail.read()["step"].tolist() == [2]
    with open(path, "a") as f:
        f.write("9\n")
    new = tail.read()
    assert new.to_dict("records") == [{"step": 3, "value": 0.9}]
    assert not tail.rewound


def test_truncate_drops_later_and_torn_rows_and_tail_rewinds(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("step,value\n1,1\n2,2\n3,3\n4,")
    tail = MetricTail(path)
    assert len(tail.read()) == 3
    assert truncate_after(path, 2) == 2
    assert path.read_text() == "step,value\n1,1\n2,2\n"
    again = tail.read()
    assert tail.rewound
    assert again["step"].tolist() == [1, 2]


def test_new_columns_pad_old_rows(tmp_path):
    path = tmp_path / "t.csv"
    log = CsvLog(path, ["step"])
    log.append({"step": 1})
    log.add_columns(["loss"])
    log.append({"step": 2, "loss": 0.25})
    log.flush()
    df = read_table(path)
    assert df.columns.tolist() == ["step", "loss"]
    assert df["loss"].isna().tolist() == [True, False]
    reopened = CsvLog(path, ["step"])
    assert reopened.columns == ["step", "loss"]


def test_missing_file_reads_as_empty_frame_with_columns(tmp_path):
    df = read_table(tmp_path / "none.csv", ["step", "x"])
    assert df.empty and df.columns.tolist() == ["step", "x"]
