"""The deployment contract of an exported policy: everything a consumer must know to feed it.

An ONNX file is only usable on a robot if it says what its inputs mean. ``policy_contract``
collects it from the checkpoint — the observation spec (beam count, angles and order, range
clip, goal encoding, previous action and scan), the policy's own observation normalisation,
the action mapping onto (v, ω) with the robot's limits, the control period, the robot and the
training world — as flat string key/values, which ``lab export`` writes into the file's
``metadata_props`` (keys prefixed ``mapless.``; structures as JSON). docs/DEPLOY.md lists them.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

CONTRACT_VERSION = 1
PREFIX = "mapless."


def policy_contract(cfg: Any, spec: Any, policy_metadata: dict[str, Any], raw_io: bool) -> dict:
    """The contract of a navigation checkpoint's policy (``cfg``: its ExperimentConfig, ``spec``
    its lab.sim ObservationSpec) for the observation graph or the ``raw_io`` graph."""
    env = cfg.make_eval_env()
    robot = env.robot
    norm = policy_metadata.get("obs_norm")
    if raw_io:
        inputs = {
            "ranges": f"float32[B, {spec.beams}] LiDAR ranges in metres at beam_angles_rad "
            "(inf/nan: no return)",
            "goal": "float32[B, 2] goal (x ahead, y left) in the robot frame, metres",
        }
        if spec.previous_action:
            inputs["prev_cmd"] = "float32[B, 2] the previous command (v m/s, omega rad/s)"
        if spec.previous_scan:
            inputs["prev_ranges"] = (
                f"float32[B, {spec.beams}] the previous step's LiDAR ranges in metres, as "
                "ranges (at the start of an episode: ranges again)"
            )
        outputs = {"cmd": "float32[B, 2] the command (v m/s, omega rad/s)"}
    else:
        inputs = {"obs": f"float32[B, {spec.size}] the observation of obs_layout"}
        outputs = {"action": "float32[B, 2] the action in [-1, 1]^2 (see action_mapping)"}
    fields: dict[str, Any] = {
        "contract_version": CONTRACT_VERSION,
        "graph": "raw_io" if raw_io else "observation",
        "inputs": inputs,
        "outputs": outputs,
        "obs_spec_version": spec.version,
        "observation_spec": spec.to_dict(),
        "obs_layout": spec.layout(),
        "beams": spec.beams,
        "beam_angles_rad": list(spec.beam_angles),
        "beam_order": "robot frame (x ahead, y left), counter-clockwise; beam 0 at "
        f"{spec.beam_angles[0]:.6g} rad",
        "range_min_m": spec.range_min,
        "range_max_m": spec.range_max,
        "range_encoding": "obs[i] = clip(range_i, range_min_m, range_max_m) / range_max_m; "
        "no return reads range_max_m",
        "goal_encoding": spec.goal_encoding,
        "goal_range_m": spec.goal_range if spec.goal_range is not None else "",
        "arena_diagonal_m": spec.arena_diagonal if spec.arena_diagonal is not None else "",
        "previous_action": spec.previous_action,
        "previous_action_encoding": "the previous action as applied, clipped to [-1, 1]; (0, 0) "
        "at the start of an episode, i.e. prev_cmd = ((v_min + v_max) / 2, 0) for the raw-io "
        "graph (a0 = 2 (v - v_min) / (v_max - v_min) - 1, a1 = omega / w_max)"
        if spec.previous_action
        else "not part of the observation",
        "previous_scan": spec.previous_scan,
        "previous_scan_encoding": "the previous control step's scaled ranges, encoded as the "
        "current ones, after the previous action; at the start of an episode the current ranges "
        "again"
        if spec.previous_scan
        else "not part of the observation",
        "obs_normalization": (
            {
                "mean": [float(x) for x in norm["mean"]],
                "std": np.sqrt(np.asarray(norm["var"], dtype=np.float64) + 1e-8).tolist(),
                "clip": float(norm["clip"]),
                "formula": "clip((obs - mean) / std, -clip, clip), inside the graph",
            }
            if norm
            else "none"
        ),
        "action_mapping": "a clipped to [-1, 1]; v = v_min + (a0 + 1) / 2 * (v_max - v_min) m/s; "
        "omega = a1 * w_max rad/s",
        "v_min_mps": robot.v_min,
        "v_max_mps": robot.v_max,
        "w_max_radps": robot.w_max,
        "robot": cfg.robot.preset,
        "robot_radius_m": robot.radius,
        "allow_reverse": cfg.robot.allow_reverse,
        "dt_s": cfg.env.dt,
        "goal_radius_m": cfg.env.goal_radius,
        "training_world": cfg.make_world().name,
        "algorithm": policy_metadata.get("algo", cfg.algo.name),
    }
    return {PREFIX + k: _text(v) for k, v in fields.items()}


def gym_contract(cfg: Any, policy_metadata: dict[str, Any]) -> dict[str, str]:
    """The (short) contract of a Gymnasium env's policy: its env id and spaces."""
    fields = {
        "contract_version": CONTRACT_VERSION,
        "graph": "observation",
        "env_id": cfg.env.id,
        "inputs": {"obs": f"float32[B, {policy_metadata['obs_shape'][0]}] the env's observation"},
        "outputs": {"action": "float32[B, a] the action in the env's bounds"},
        "action_low": policy_metadata["action_low"],
        "action_high": policy_metadata["action_high"],
        "algorithm": policy_metadata.get("algo", cfg.algo.name),
    }
    return {PREFIX + k: _text(v) for k, v in fields.items()}


def _text(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value)
