"""The Dynamic Window Approach (Fox, Burgard & Thrun 1997): a classical local planner that
drives from the same LiDAR scan and goal a learned policy observes — no map.

Each control period, for each robot of a batch:

1. **Dynamic window.** The velocities reachable within one period from the current command
   (v, ω) under the acceleration limits ``acc_v``, ``acc_w``, cut to the robot's limits
   [v_min, v_max] × [−ω_max, ω_max]; ``v_samples`` × ``w_samples`` commands on a grid over it.
   The current command is the observation's previous action (the simulator drives the
   command it is given, so the command is the velocity); an observation without it gets the
   whole velocity range. The simulator itself has no acceleration limit: ``acc_v`` and
   ``acc_w`` are the planner's, TurtleBot3's navigation defaults unless tuned.
2. **Forward simulation.** Each command's exact arc of constant (v, ω) for ``horizon_s``,
   sampled at ``horizon_points`` instants (the robot's pose in its own frame now).
3. **Obstacles from the scan.** Each beam that hit something is a point in the robot frame;
   neighbouring beams whose points lie within ``link_gap`` m of each other are joined by a
   segment (a wall between two beams, which beams 10° apart would otherwise leave open).
4. **Admissible arcs.** An arc whose footprint (radius + ``margin``) comes nearer to a point
   or segment than that at any sample is rejected (a robot already that close must not get
   closer). Turning in place never moves the footprint, so it stays admissible whenever the
   window holds v = v_min = 0; with nothing admissible the robot brakes as hard as the
   window allows, straight on.
5. **Cost** (smallest wins), each term scaled to about [0, 1]:
   ``w_progress`` · (d_best − d_now) / (v_max · horizon_s), d_best the nearest the arc comes
   to the goal (an episode ends on entering the goal disc);
   ``w_heading`` · |bearing of the goal from the arc's end pose| / π;
   ``w_clearance`` · (1 − min(clearance, clearance_cap) / clearance_cap), clearance the
   smallest gap between footprint and obstacles along the arc;
   ``w_speed`` · (1 − v / v_max).

Everything is numpy, vectorised over the samples and over the batch (chunks of
``_CHUNK`` robots bound the memory). The planner keeps no state between calls: its command
depends on the observation alone, so any batch of observations, in any order, gets the same
commands (evaluation pools, playback, stress maps). It lives in lab.sim because it is a
controller of the simulated robot written against lab.sim's own specs (`RobotSpec`,
`ObservationSpec`), needs neither torch nor the engine, and so can be used by anything that
uses the simulator; lab.server makes it a shipped policy (lab/server/planners.py).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lab.sim.observation import ObservationSpec
from lab.sim.robot import RobotSpec

_CHUNK = 16  # robots per vectorised block: [16, 231 arcs, 10 instants, 36 segments] float64
_FAR = 1.0e3  # m: where beams that hit nothing are put (never near any arc)

# name -> (lower bound, upper bound, integer): the allowed range of each parameter
_RANGES: dict[str, tuple[float, float, bool]] = {
    "horizon_s": (0.2, 5.0, False),
    "horizon_points": (2, 50, True),
    "v_samples": (2, 50, True),
    "w_samples": (3, 101, True),
    "acc_v": (0.1, 100.0, False),
    "acc_w": (0.1, 100.0, False),
    "margin": (0.0, 0.3, False),
    "link_gap": (0.0, 1.0, False),
    "clearance_cap": (0.05, 3.0, False),
    "w_progress": (0.0, 100.0, False),
    "w_heading": (0.0, 100.0, False),
    "w_clearance": (0.0, 100.0, False),
    "w_speed": (0.0, 100.0, False),
}


@dataclass(frozen=True)
class DWAParams:
    """The planner's parameters (module docstring); the defaults follow TurtleBot3's
    dwa_local_planner configuration (1.5 s of simulated time, acceleration limits
    2.5 m/s² and 3.2 rad/s²), with fewer samples. Out-of-range values raise a one-line
    ValueError naming the parameter and its range (`check`)."""

    horizon_s: float = 1.5
    horizon_points: int = 10
    v_samples: int = 11
    w_samples: int = 21
    acc_v: float = 2.5  # m/s²
    acc_w: float = 3.2  # rad/s²
    margin: float = 0.03  # m added to the footprint radius when rejecting arcs
    link_gap: float = 0.3  # m: neighbouring beam hits closer than this are one wall
    clearance_cap: float = 0.5  # m: clearance beyond this earns nothing more
    w_progress: float = 1.0
    w_heading: float = 0.5
    w_clearance: float = 0.3
    w_speed: float = 0.2

    def __post_init__(self) -> None:
        self.check()

    def check(self, prefix: str = "") -> None:
        """Raise a ValueError "<prefix><name>: must be ..." for the first parameter out of range."""
        for name, (low, high, integer) in _RANGES.items():
            value = getattr(self, name)
            kind = "an integer" if integer else "a number"
            ok = not isinstance(value, bool) and isinstance(value, int if integer else int | float)
            if not ok or not low <= value <= high or (not integer and not math.isfinite(value)):
                raise ValueError(
                    f"{prefix}{name}: must be {kind} in [{low:g}, {high:g}], got {value!r}"
                )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], prefix: str = "") -> DWAParams:
        """Parameters from a mapping (missing ones take the defaults); an unknown key or a bad
        value is a ValueError naming ``prefix`` + the key."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(
                f"{prefix}{unknown[0]}: unknown DWA parameter (allowed: {', '.join(names)})"
            )
        params = cls.__new__(cls)  # check with the prefix before the dataclass's own check
        for f in dataclasses.fields(cls):
            object.__setattr__(params, f.name, data.get(f.name, f.default))
        params.check(prefix)
        return cls(**{f.name: getattr(params, f.name) for f in dataclasses.fields(cls)})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class DWAPlanner:
    """DWA for one robot and observation layout: ``act(obs)`` like a policy's.

    ``robot`` gives the velocity limits and the footprint, ``spec`` how to read the
    observation (beam angles, range and goal scales, previous action), ``dt`` the control
    period the dynamic window spans. ``act`` takes observations [B, d] or [d] and returns
    actions in [−1, 1]² (the env's action space) of the same leading shape, float32.
    """

    def __init__(
        self, robot: RobotSpec, spec: ObservationSpec, dt: float, params: DWAParams | None = None
    ) -> None:
        if not dt > 0:
            raise ValueError(f"dt: must be > 0, got {dt}")
        self.robot, self.spec, self.dt = robot, spec, float(dt)
        self.params = params if params is not None else DWAParams()
        angles = np.asarray(spec.beam_angles, dtype=np.float64)
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        # the last beam neighbours the first only when the scan closes the circle
        spacing = angles[1] - angles[0] if len(angles) > 1 else 2.0 * np.pi
        self._closed = (
            len(angles) > 2 and abs(angles[0] + 2.0 * np.pi - angles[-1] - spacing) < 1e-6
        )
        p = self.params
        self._times = p.horizon_s * np.arange(1, p.horizon_points + 1) / p.horizon_points
        self._grid_v = np.linspace(0.0, 1.0, p.v_samples)
        self._grid_w = np.linspace(0.0, 1.0, p.w_samples)

    # --- reading the observation -----------------------------------------------------------

    def _read(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ranges m [B, n], goal xy in the robot frame [B, 2], current v [B], ω [B])."""
        spec, n = self.spec, self.spec.beams
        if obs.shape[1] != spec.size:
            raise ValueError(
                f"obs: expected {spec.size} entries per observation, got {obs.shape[1]}"
            )
        ranges = obs[:, :n].astype(np.float64) * spec.range_max
        distance = obs[:, n].astype(np.float64) * spec.goal_scale()
        goal = distance[:, None] * np.stack([obs[:, n + 2], obs[:, n + 1]], axis=1)
        if spec.previous_action:
            v, w = self.robot.velocities(obs[:, n + 3 : n + 5])
        else:  # the current velocity is unknown: the window is every velocity
            v = np.full(len(obs), 0.5 * (self.robot.v_min + self.robot.v_max))
            w = np.zeros(len(obs))
        return ranges, goal, np.asarray(v, dtype=np.float64), np.asarray(w, dtype=np.float64)

    def _obstacles(self, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment ends a, b [B, n, 2] in the robot frame: beam i's hit joined to beam i+1's
        when both hit and lie within link_gap; a lone hit is a point (a == b)."""
        hit = ranges < self.spec.range_max * (1.0 - 1e-6)
        pts = np.stack([ranges * self._cos, ranges * self._sin], axis=-1)
        pts[~hit] = _FAR
        nxt = np.roll(pts, -1, axis=1)
        linked = hit & np.roll(hit, -1, axis=1)
        linked &= np.linalg.norm(nxt - pts, axis=-1) < self.params.link_gap
        if not self._closed:
            linked[:, -1] = False
        b = np.where(linked[..., None], nxt, pts)
        return pts, b

    # --- planning ----------------------------------------------------------------------------

    def commands(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chosen (v m/s, ω rad/s) for each observation of a batch [B, d]."""
        obs = np.asarray(obs, dtype=np.float64)
        v_out, w_out = np.empty(len(obs)), np.empty(len(obs))
        for lo in range(0, len(obs), _CHUNK):
            v_out[lo : lo + _CHUNK], w_out[lo : lo + _CHUNK] = self._plan(obs[lo : lo + _CHUNK])
        return v_out, w_out

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions in [−1, 1]² for observations [B, d] (or one observation [d])."""
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        v, w = self.commands(batch)
        actions = self.robot.actions(v, w).astype(np.float32)
        return actions[0] if single else actions

    def _window(self, v: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sampled commands [B, S] over each robot's dynamic window."""
        p, r, dt = self.params, self.robot, self.dt
        v_lo = np.maximum(r.v_min, v - p.acc_v * dt)
        v_hi = np.minimum(r.v_max, v + p.acc_v * dt)
        w_lo = np.maximum(-r.w_max, w - p.acc_w * dt)
        w_hi = np.minimum(r.w_max, w + p.acc_w * dt)
        vs = v_lo[:, None] + (v_hi - v_lo)[:, None] * self._grid_v  # [B, nv]
        ws = w_lo[:, None] + (w_hi - w_lo)[:, None] * self._grid_w  # [B, nw]
        b = len(v)
        return (
            np.repeat(vs, p.w_samples, axis=1).reshape(b, -1),
            np.tile(ws, (1, p.v_samples)).reshape(b, -1),
        )

    def _arcs(self, vs: np.ndarray, ws: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses (x, y, yaw) [B, S, K] along each command's exact arc, in the robot frame."""
        t = self._times
        turn = ws[..., None] * t  # [B, S, K]
        dist = vs[..., None] * t
        # x = v/ω sin(ωt), y = v/ω (1 − cos ωt), written with sinc so that ω = 0 is exact
        x = dist * np.sinc(turn / np.pi)
        y = dist * 0.5 * turn * np.sinc(turn / (2.0 * np.pi)) ** 2
        return x, y, turn

    def _plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, r = self.params, self.robot
        ranges, goal, v0, w0 = self._read(obs)
        vs, ws = self._window(v0, w0)
        x, y, yaw = self._arcs(vs, ws)
        a, b = self._obstacles(ranges)

        # the footprint's gap to the scan's obstacles along each arc, and where it stands now
        origin = np.zeros((len(obs), 1, 1))
        at_origin = _distance(origin, origin, a, b, nearest=False)[:, 0, 0]  # [B, n]
        now = at_origin.min(-1) - r.radius  # [B]
        # only segments an arc can come within clearance_cap of matter: the nearest m of them
        reach = np.abs(vs).max() * p.horizon_s + r.radius + max(p.margin, p.clearance_cap)
        m = max(1, int((at_origin < reach).sum(-1).max()))
        keep = np.argsort(at_origin, axis=1)[:, :m, None]
        a, b = np.take_along_axis(a, keep, axis=1), np.take_along_axis(b, keep, axis=1)
        clearance = _distance(x, y, a, b).min(-1) - r.radius  # [B, S]
        admissible = clearance >= np.minimum(p.margin, now - 1e-9)[:, None]

        # goal progress and heading
        dx, dy = goal[:, None, None, 0] - x, goal[:, None, None, 1] - y
        d_now = np.hypot(goal[:, 0], goal[:, 1])
        d_best = np.hypot(dx, dy).min(-1)
        bearing = np.arctan2(dy[..., -1], dx[..., -1]) - yaw[..., -1]
        bearing = np.abs(np.remainder(bearing + np.pi, 2.0 * np.pi) - np.pi)
        progress = (d_best - d_now[:, None]) / (r.v_max * p.horizon_s)
        safe = np.clip(clearance, 0.0, p.clearance_cap) / p.clearance_cap
        cost = (
            p.w_progress * progress
            + p.w_heading * bearing / np.pi
            + p.w_clearance * (1.0 - safe)
            + p.w_speed * (1.0 - vs / r.v_max)
        )
        cost = np.where(admissible, cost, np.inf)
        best = np.argmin(cost, axis=1)
        rows = np.arange(len(obs))
        v, w = vs[rows, best], ws[rows, best]
        stuck = ~admissible.any(axis=1)  # brake straight on
        v = np.where(stuck, np.maximum(r.v_min, v0 - p.acc_v * self.dt), v)
        w = np.where(stuck, 0.0, w)
        return v, w


def _distance(
    qx: np.ndarray, qy: np.ndarray, a: np.ndarray, b: np.ndarray, nearest: bool = True
) -> np.ndarray:
    """Distance from each point (qx, qy) [B, S, K] to the nearest segment a–b [B, m, 2]:
    [B, S, K]; with ``nearest=False`` to every segment, [B, S, K, m]."""
    ax, ay = a[:, None, None, :, 0], a[:, None, None, :, 1]  # [B, 1, 1, m]
    ex, ey = b[:, None, None, :, 0] - ax, b[:, None, None, :, 1] - ay
    inv = 1.0 / np.maximum(ex * ex + ey * ey, 1e-12)
    dx, dy = qx[..., None] - ax, qy[..., None] - ay  # [B, S, K, m]
    t = np.clip((dx * ex + dy * ey) * inv, 0.0, 1.0)
    dx -= t * ex
    dy -= t * ey
    d2 = dx * dx + dy * dy
    return np.sqrt(d2.min(-1) if nearest else d2)
