"""ONNX export of a checkpoint's deterministic policy (the thesis shipped ONNX policies)."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import torch

from lab.server.checkpoint import load_policy


def export_onnx(checkpoint: str | Path, out: str | Path) -> Path:
    """Write `checkpoint`'s policy as ONNX: input "obs" [B, d] float32, output "action" [B, a]."""
    if importlib.util.find_spec("onnx") is None:  # torch's exporter writes through it
        raise ValueError("lab export needs the onnx package: pip install 'mapless-lab[onnx]'")
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"-o: {out} is a folder; give the ONNX file to write, e.g. policy.onnx")
    if out.parent and not out.parent.is_dir():
        raise FileNotFoundError(f"output folder does not exist: {out.parent}")
    policy = load_policy(checkpoint)
    obs_dim = int(policy.metadata["obs_shape"][0])
    example = torch.zeros(1, obs_dim, dtype=torch.float32)
    # The TorchScript exporter: the dynamo one needs onnxscript, which is not a dependency,
    # and a plain MLP exports identically either way.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            policy,
            (example,),
            str(out),
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            dynamo=False,
        )
    return out
