"""The learning benchmark on a GPU when one is there: the same experiment on each device.

Trains one experiment file (default: the cluttered-world SAC row, experiments/nav/cluttered.toml)
with ``train.device`` set to each device asked for — by default "cpu" and, when torch sees a
GPU, "cuda" — for the same step budget and seed, and records per device the wall-clock time,
env steps per second, the evaluation curve (success rate by step) and the best success rate,
with the machine's torch, CUDA and GPU names, as one JSON file:

    python -m experiments.gpu.learning_benchmark                       # cpu, + cuda if present
    python -m experiments.gpu.learning_benchmark --steps 200000 --devices cuda --out r.json

Without a GPU the "cuda" row is skipped with the reason recorded (``"skipped"``), so the
script runs anywhere; asking for ``--devices cuda`` explicitly on a machine without one fails
with the engine's one-line error.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from lab.server import ExperimentConfig, load_config, train_config

DEFAULT_EXPERIMENT = Path(__file__).resolve().parents[1] / "nav" / "cluttered.toml"
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "learning_benchmark.json"


def run_device(cfg: ExperimentConfig, device: str, runs_dir: Path) -> dict[str, Any]:
    """Train ``cfg`` on ``device``; its timing and evaluation curve."""
    cfg = cfg.with_overrides({"train.device": device})
    t0 = time.perf_counter()
    result = train_config(cfg, runs_dir=runs_dir, name=f"bench-{device.replace(':', '')}")
    wall = time.perf_counter() - t0
    evals = result.run.evals()
    curve = [
        {"step": int(row.step), "success_rate": float(row.success_rate)}
        for row in evals.itertuples()
    ]
    return {
        "device": device,
        "status": result.status,
        "steps": int(result.step),
        "wall_s": round(wall, 2),
        "steps_per_s": round(result.step / wall, 1) if wall > 0 else None,
        "evals": curve,
        "best_success_rate": max((c["success_rate"] for c in curve), default=None),
    }


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    cuda = torch.cuda.is_available()
    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cuda_build": torch.version.cuda,
        "gpu": torch.cuda.get_device_name(0) if cuda else None,
        "cpu": platform.processor() or platform.machine(),
        "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def benchmark(
    experiment: Path, steps: int | None, devices: list[str] | None, seed: int
) -> dict[str, Any]:
    """The benchmark's record: the experiment, the machine and one row per device."""
    cfg = load_config(experiment)
    overrides: dict[str, Any] = {"train.seed": seed}
    if steps is not None:
        overrides["train.total_steps"] = steps
        every = max(1, steps // 4)
        overrides.update({"train.eval_every": every, "train.checkpoint_every": every})
    cfg = cfg.with_overrides(overrides)
    rows: list[dict[str, Any]] = []
    wanted = devices or ["cpu", "cuda"]
    with tempfile.TemporaryDirectory() as tmp:
        for device in wanted:
            if devices is None and device == "cuda" and not torch.cuda.is_available():
                rows.append({"device": device, "skipped": "torch sees no CUDA GPU"})
                continue
            rows.append(run_device(cfg, device, Path(tmp)))
    return {
        "experiment": str(experiment),
        "total_steps": cfg.train.total_steps,
        "seed": seed,
        "machine": machine(),
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--experiment", type=Path, default=DEFAULT_EXPERIMENT)
    p.add_argument("--steps", type=int, help="step budget (default: the experiment's)")
    p.add_argument("--devices", nargs="+", help='devices to run (default: "cpu", + "cuda")')
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = p.parse_args(argv)
    record = benchmark(args.experiment, args.steps, args.devices, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
