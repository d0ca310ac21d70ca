"""`lab bench serve`: pages connected to a real `lab serve` while a run trains, the playback
rate each one sees and how fast a control change reaches the others (the numbers depend on the
machine; here only that they are measured)."""

from __future__ import annotations

import json

from lab.cli import main


def test_bench_serve_measures_playback_and_control_latency(capsys) -> None:
    assert main(["bench", "serve", "--clients", "3", "--seconds", "4", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["clients"] == 3 and len(result["playback_hz"]["per_client"]) == 3
    # every page saw the robot move, faster than the pacer's 1 frame/s for a page that never
    # acknowledges (lab/ui/pacing.py): the benchmark's pages answer as a browser tab does
    assert result["playback_hz"]["min"] > 3
    lat = result["control_latency_s"]
    assert lat["changes"] >= 3 and lat["deliveries"] + lat["missed"] == 2 * lat["changes"]
    assert lat["deliveries"] > 0 and 0 < lat["median"] < 5
    assert result["training"]["status"] == "running" and result["training"]["steps_per_s"] > 0
    assert {"load_avg_before", "load_avg_after", "meets_targets"} <= set(result)


def test_bench_serve_refuses_a_single_client(capsys) -> None:
    assert main(["bench", "serve", "--clients", "1"]) == 2
    assert "--clients: must be >= 2" in capsys.readouterr().err
