"""`lab bench sim` prints one row per case and the batch beats the per-env reference."""

from __future__ import annotations

import json

import pytest

from lab.cli import main
from lab.sim import benchmark
from lab.sim.benchmark import format_table, run_sim_benchmark


def test_bench_sim_json_lists_every_case(capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(benchmark, "BATCHES", (1, 16))  # the full grid is for humans
    assert main(["bench", "sim", "--json", "--seconds", "0.02"]) == 0
    rows = json.loads(capsys.readouterr().out)
    cases = {(r["impl"], r["batch"], r["beams"]) for r in rows}
    assert cases == {("gymnasium.make", 1, 36)} | {
        (impl, b, n) for impl in ("batched", "reference") for b in (1, 16) for n in (36, 360)
    }
    assert all(r["world"] == "cluttered" and r["env_steps_per_s"] > 0 for r in rows)
    assert all(r["env_steps_per_cpu_s"] >= 0.5 * r["env_steps_per_s"] for r in rows)


def test_batch_beats_the_reference_and_table_shows_it() -> None:
    rows = run_sim_benchmark(seconds=0.2, batches=(64,), beams=(36,))
    speed = {r["impl"]: r["env_steps_per_s"] for r in rows}
    assert speed["batched"] > 10 * speed["reference"]
    table = format_table(rows)
    assert "batched" in table and "x" in table.splitlines()[2]


def test_default_grid_is_the_issue_grid() -> None:
    assert benchmark.BATCHES == (1, 64, 256, 1024) and benchmark.BEAMS == (36, 360)


def test_bench_rejects_bad_seconds(capsys) -> None:
    assert main(["bench", "sim", "--seconds", "0"]) == 2
    assert "seconds: must be > 0" in capsys.readouterr().err
