"""`lab bench train --seeds S`: the row contract, measured for real on a tiny case."""

from __future__ import annotations

import pytest
import torch

from lab.cli import main
from lab.server.bench_seeds import format_table, run_seeds_benchmark

KEYS = ["algo", "env", "hidden", "seeds", "lab_batched_sps", "lab_unbatched_sps", "sb3_sps",
        "ratio_sb3", "ratio_unbatched", "precision", "threads"]  # fmt: skip


def test_rows_hold_the_three_aggregate_rates_and_their_ratios():
    pytest.importorskip("stable_baselines3")
    rows = run_seeds_benchmark(seeds=2, steps=5, algos=("td3",), hiddens=((16, 16),),
                               threads=(1, 2))  # fmt: skip
    assert [r["threads"] for r in rows] == [1, 2]
    assert rows[0]["sb3_sps"] == rows[1]["sb3_sps"]  # the baselines measured once for both
    row = rows[1]
    assert list(row) == KEYS
    assert (row["algo"], row["hidden"], row["seeds"], row["precision"]) == ("td3", "16x16", 2,
                                                                         "fp32")  # fmt: skip
    assert torch.get_num_threads() == 1  # the batched learner's threads were its own
    for key in ("lab_batched_sps", "lab_unbatched_sps", "sb3_sps"):
        assert row[key] > 0
    assert row["ratio_sb3"] == pytest.approx(row["lab_batched_sps"] / row["sb3_sps"], abs=0.02)
    assert row["ratio_unbatched"] == pytest.approx(
        row["lab_batched_sps"] / row["lab_unbatched_sps"], abs=0.02
    )
    assert "td3" in format_table(rows).splitlines()[1]


def test_bad_seed_count_is_one_line(capsys):
    assert main(["bench", "train", "--seeds", "0"]) == 2
    assert "--seeds: must be >= 1, got 0" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "message"), [
    (["--seeds", "2", "--threads", "1,0"], "threads: each must be in 1..64, got [1, 0]"),
    (["--seeds", "2", "--threads", "two"], "comma-separated integers, got 'two'"),
    (["--threads", "2"], "--threads: goes with --seeds"),
])  # fmt: skip
def test_bad_thread_count_is_one_line(capsys, argv, message):
    assert main(["bench", "train", *argv]) == 2
    assert message in capsys.readouterr().err
