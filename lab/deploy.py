"""Run an exported raw-io policy on a robot, without ROS: scan + goal + last command -> (v, ω).

``DeployedPolicy`` opens a ``lab export --raw-io`` file with onnxruntime (the ``deploy`` extra;
imported only here), reads its contract from ``metadata_props`` (lab.server.contract), and
turns one LaserScan (any beam count and angle range, ``lab.sim.scan``), the goal in the robot
frame and the previous command into the next command. A ROS 2 node only has to convert
messages (docs/DEPLOY.md); everything that decides what the policy sees is here and tested
against the simulator.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lab.sim.observation import ObservationSpec
from lab.sim.scan import ScanLayout, ScanResampler

PREFIX = "mapless."


class DeployedPolicy:
    """A raw-io ONNX policy and the scan resampling its contract asks for."""

    def __init__(self, path: str | Path) -> None:
        import onnxruntime as ort

        self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        meta = self.session.get_modelmeta().custom_metadata_map
        if meta.get(PREFIX + "graph") != "raw_io":
            raise ValueError(
                f"{path}: not a raw-io policy (export it with `lab export CKPT -o FILE --raw-io`)"
            )
        self.contract = {k.removeprefix(PREFIX): v for k, v in meta.items()}
        self.spec = ObservationSpec.from_dict(json.loads(self.contract["observation_spec"]))
        self.dt = float(self.contract["dt_s"])
        self.goal_radius = float(self.contract["goal_radius_m"])
        self.limits = tuple(
            float(self.contract[k]) for k in ("v_min_mps", "v_max_mps", "w_max_radps")
        )
        self._resampler: ScanResampler | None = None

    @property
    def start_command(self) -> tuple[float, float]:
        """The "previous command" of an episode's first step: the command of action (0, 0),
        which is what the policy saw at every reset in training (not a standstill)."""
        v_min, v_max, _ = self.limits
        return (v_min + v_max) / 2.0, 0.0

    def resampler(self, layout: ScanLayout) -> ScanResampler:
        """The resampler for scans of ``layout`` (rebuilt only when the layout changes)."""
        if self._resampler is None or self._resampler.layout != layout:
            self._resampler = ScanResampler(self.spec, layout)
        return self._resampler

    def command(
        self,
        scan_ranges: np.ndarray,
        layout: ScanLayout,
        goal_xy: tuple[float, float],
        prev_cmd: tuple[float, float] | None = None,
        prev_scan_ranges: np.ndarray | None = None,
    ) -> tuple[float, float]:
        """The next (v m/s, ω rad/s) from one scan, the goal in the robot frame (m), the
        command sent last (None at the start of a run: ``start_command``) and, for a policy
        that reads the previous scan, the scan of the step before in the same layout (None at
        the start of a run: this scan again)."""
        if prev_cmd is None:
            prev_cmd = self.start_command
        resampler = self.resampler(layout)

        def batch(scan: np.ndarray) -> np.ndarray:
            return resampler.ranges(scan).astype(np.float32)[None]

        ranges = batch(scan_ranges)
        feeds = {"ranges": ranges, "goal": np.asarray([goal_xy], dtype=np.float32)}
        if self.spec.previous_action:
            feeds["prev_cmd"] = np.asarray([prev_cmd], dtype=np.float32)
        if self.spec.previous_scan:
            feeds["prev_ranges"] = ranges if prev_scan_ranges is None else batch(prev_scan_ranges)
        (cmd,) = self.session.run(["cmd"], feeds)
        return float(cmd[0, 0]), float(cmd[0, 1])
