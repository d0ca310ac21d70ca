"""`lab bench learn`: the time-to-competence rows, their summary and the plot, on tiny budgets."""

from __future__ import annotations

import json
import math
import time

import pytest

from lab.cli import main
from lab.server.bench_learn import Curve, Schedule, _row, learner_config, summarise

ROW_KEYS = {"learner", "world", "seed", "t80_s", "t90_s", "t95_s", "steps80", "steps90",
            "steps95", "success_final", "budget_s", "eval_s", "curve"}  # fmt: skip


def test_schedule_pauses_the_clock_for_evaluations_and_ends_at_the_budget() -> None:
    seen = []

    def heldout(policy) -> float:
        seen.append(policy)
        time.sleep(0.2)  # an evaluation the training clock must not count
        return 0.5

    schedule = Schedule(budget_s=0.6, eval_every_s=0.2, heldout=heldout)
    t0 = time.perf_counter()
    schedule.start()
    steps = 0
    while schedule.tick(steps, lambda: "policy"):
        steps += 1
        time.sleep(0.001)
    wall = time.perf_counter() - t0
    points = schedule.curve.points
    assert schedule.done and seen and len(seen) == len(points)
    times = [t for t, _, _ in points]
    assert times == sorted(times) and times[-1] >= 0.6
    assert [n for _, n, _ in points] == sorted(n for _, n, _ in points)
    assert schedule.curve.eval_s >= 0.2 * len(seen)
    assert schedule.clock.read() <= wall - schedule.curve.eval_s + 0.01


def test_curve_first_crossings_and_the_summary_count_misses_at_the_budget() -> None:
    curve = Curve([(1.0, 100, 0.5), (2.0, 200, 0.85), (3.0, 300, 0.92), (4.0, 400, 0.9)])
    assert curve.first(0.8) == (2.0, 200) and curve.first(0.9) == (3.0, 300)
    assert curve.first(0.95) is None
    late = Curve([(59.0, 100, 0.85), (63.2, 200, 0.92)])  # the final evaluation, past 60 s
    assert late.first(0.9, budget_s=60.0) is None and late.first(0.9) == (63.2, 200)
    row = _row("a", "cluttered", 0, 60.0, late)
    assert row["t90_s"] is None and row["success_final"] == 0.92
    rows = [
        {"learner": "a", "t80_s": 2.0, "t90_s": 3.0, "t95_s": None, "budget_s": 10.0,
         "success_final": 0.9},
        {"learner": "a", "t80_s": 4.0, "t90_s": None, "t95_s": None, "budget_s": 10.0,
         "success_final": 0.85},
        {"learner": "a", "t80_s": 6.0, "t90_s": 5.0, "t95_s": None, "budget_s": 10.0,
         "success_final": 0.95},
    ]  # fmt: skip
    (s,) = summarise(rows)
    assert (s["median_t80_s"], s["median_t90_s"], s["median_t95_s"]) == (4.0, 5.0, 10.0)
    assert (s["reached80"], s["reached90"], s["reached95"], s["seeds"]) == (3, 2, 0, 3)


def test_unknown_learner_and_bad_arguments_fail_before_training(capsys) -> None:
    with pytest.raises(ValueError, match=r"learners: unknown learner 'nope' \(allowed: lab, "):
        learner_config("nope", "cluttered")
    assert main(["bench", "learn", "--learners", "lab,nope", "--json"]) == 2
    assert "unknown learner 'nope'" in capsys.readouterr().err
    assert main(["bench", "learn", "--budget-s", "0"]) == 2
    assert "budget_s: must be > 0" in capsys.readouterr().err
    assert main(["bench", "learn", "--world", "atlantis"]) == 2
    assert "neither a preset" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_learn_json_rows_for_lab_and_an_sb3_peer(tmp_path, capsys) -> None:
    plot = tmp_path / "learn.png"
    args = ["bench", "learn", "--learners", "lab,sb3-ppo", "--seeds", "1", "--budget-s", "1.5",
            "--eval-every-s", "0.75", "--json", "--plot", str(plot)]  # fmt: skip
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert [r["learner"] for r in result["rows"]] == ["lab", "sb3-ppo"]
    for row in result["rows"]:
        assert set(row) == ROW_KEYS
        assert row["world"] == "cluttered" and row["seed"] == 0 and row["budget_s"] == 1.5
        assert 0.0 <= row["success_final"] <= 1.0 and row["eval_s"] > 0
        # PPO's first rollout and its update can outlast the budget: one evaluation at least
        assert row["curve"] and row["curve"][-1][0] >= 1.5
        assert row["success_final"] == row["curve"][-1][2]
        for tag in (80, 90, 95):
            t, n = row[f"t{tag}_s"], row[f"steps{tag}"]
            assert (t is None) == (n is None)
            assert t is None or (0 < t <= row["curve"][-1][0] and n > 0)
    assert [s["learner"] for s in result["summary"]] == ["lab", "sb3-ppo"]
    for s in result["summary"]:
        assert s["seeds"] == 1 and math.isfinite(s["median_t90_s"])
    assert plot.stat().st_size > 10_000
