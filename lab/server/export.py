"""ONNX export of a checkpoint's deterministic policy, with its deployment contract.

Two graphs: the observation graph (input "obs" [B, d] float32 in the policy's observation
layout, output "action" [B, a] in the env's action bounds) and, for navigation policies, the
``raw_io`` graph a robot can call with sensor units — "ranges" [B, n] LiDAR ranges in metres,
"goal" [B, 2] the goal in the robot frame in metres, when the policy reads its previous
action "prev_cmd" [B, 2] the previous (v m/s, ω rad/s) and, when it reads the previous scan,
"prev_ranges" [B, n] the previous step's ranges in metres — that outputs "cmd" [B, 2] (v m/s,
ω rad/s). The raw graph holds the whole feature pipeline (range clip and scale, goal encoding,
previous command to action, the policy's own observation normalisation) and the action
mapping. Both files carry the contract (lab.server.contract) in ``metadata_props``.
"""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path
from typing import Any

import torch
from torch import nn

from lab.server.checkpoint import (
    checkpoint_config,
    checkpoint_observation,
    load_checkpoint,
    load_policy,
)
from lab.server.contract import gym_contract, policy_contract
from lab.server.planners import is_planner_file


class RawIOPolicy(nn.Module):
    """Sensor units in, (v, ω) out: the observation features and action mapping around a
    Policy, the same arithmetic as lab.sim (``ObservationSpec.features``, the kernels' action
    mapping) in float32."""

    def __init__(self, policy: nn.Module, spec: Any, robot: Any) -> None:
        super().__init__()
        self.policy = policy
        self.range_min, self.range_max = float(spec.range_min), float(spec.range_max)
        self.goal_scale = float(spec.goal_scale())
        self.previous_action = bool(spec.previous_action)
        self.previous_scan = bool(spec.previous_scan)
        self.v_min, self.v_max, self.w_max = float(robot.v_min), float(robot.v_max), robot.w_max

    def _scaled(self, ranges: torch.Tensor) -> torch.Tensor:
        r = torch.where(torch.isfinite(ranges), ranges, torch.full_like(ranges, self.range_max))
        return r.clamp(self.range_min, self.range_max) / self.range_max

    def forward(self, ranges: torch.Tensor, goal: torch.Tensor, *previous: torch.Tensor):
        """``previous``: prev_cmd with the previous action, then prev_ranges with the scan."""
        parts = [self._scaled(ranges)]
        gx, gy = goal[:, 0:1], goal[:, 1:2]
        d = torch.sqrt(gx * gx + gy * gy)
        positive = d > 0
        safe = torch.where(positive, d, torch.ones_like(d))
        parts += [
            (d / self.goal_scale).clamp(max=1.0),
            torch.where(positive, gy / safe, torch.zeros_like(d)),
            torch.where(positive, gx / safe, torch.ones_like(d)),
        ]
        if self.previous_action:
            v, w = previous[0][:, 0:1], previous[0][:, 1:2]
            a0 = 2.0 * (v - self.v_min) / (self.v_max - self.v_min) - 1.0
            parts += [a0.clamp(-1.0, 1.0), (w / self.w_max).clamp(-1.0, 1.0)]
        if self.previous_scan:
            parts.append(self._scaled(previous[-1]))
        a = self.policy(torch.cat(parts, dim=1)).clamp(-1.0, 1.0)
        v = self.v_min + (a[:, 0:1] + 1.0) * 0.5 * (self.v_max - self.v_min)
        return torch.cat([v, a[:, 1:2] * self.w_max], dim=1)


def export_onnx(checkpoint: str | Path, out: str | Path, raw_io: bool = False) -> Path:
    """Write ``checkpoint``'s policy as ONNX (the observation graph, or with ``raw_io`` the
    sensor-units graph; see the module docstring), its contract in ``metadata_props``."""
    if importlib.util.find_spec("onnx") is None:  # torch's exporter writes through it
        raise ValueError("lab export needs the onnx package: pip install 'mapless-lab[onnx]'")
    import onnx  # an optional extra ([onnx]): imported only once it is known to be there

    out = Path(out)
    if out.is_dir():
        raise ValueError(f"-o: {out} is a folder; give the ONNX file to write, e.g. policy.onnx")
    if out.parent and not out.parent.is_dir():
        raise FileNotFoundError(f"output folder does not exist: {out.parent}")
    if is_planner_file(checkpoint):
        load_checkpoint(checkpoint)  # refuses a planner, saying why (it has no network)
    policy = load_policy(checkpoint)
    cfg = checkpoint_config(checkpoint)
    if cfg.is_gym:
        if raw_io:
            raise ValueError(
                f"raw_io: {checkpoint} is a policy for the Gymnasium env {cfg.env.id!r}, which "
                "has no LiDAR or goal; raw_io applies to navigation policies only"
            )
        props = gym_contract(cfg, policy.metadata)
    else:
        spec = checkpoint_observation(checkpoint)
        props = policy_contract(cfg, spec, policy.metadata, raw_io)
    if raw_io:
        module: nn.Module = RawIOPolicy(policy, spec, cfg.make_eval_env().robot)
        inputs = {"ranges": torch.zeros(1, spec.beams), "goal": torch.ones(1, 2)}
        if spec.previous_action:
            inputs["prev_cmd"] = torch.zeros(1, 2)
        if spec.previous_scan:
            inputs["prev_ranges"] = torch.zeros(1, spec.beams)
        names, example, output = list(inputs), list(inputs.values()), "cmd"
    else:
        module = policy
        example = [torch.zeros(1, int(policy.metadata["obs_shape"][0]))]
        names, output = ["obs"], "action"
    _export(module, example, names, output, out)
    model = onnx.load(str(out))
    onnx.helper.set_model_props(model, props)
    onnx.save(model, str(out))
    return out


def _export(
    module: nn.Module, example: list[torch.Tensor], names: list[str], output: str, out: Path
) -> None:
    # The TorchScript exporter: the dynamo one needs onnxscript, which is not a dependency,
    # and these small graphs export identically either way.
    axes = {name: {0: "batch"} for name in [*names, output]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            tuple(example),
            str(out),
            input_names=names,
            output_names=[output],
            dynamic_axes=axes,
            dynamo=False,
        )
