"""Playback: a policy drives one lab.sim NavEnv in the edited world, in real time × speed.

`Player` runs in its own thread in the UI process (inference is a tiny MLP on the CPU). It keeps a
simulation clock: each view frame (``FRAME_HZ``) advances it by the frame's wall time × speed,
takes as many env steps as fit, and renders the robot at the pose interpolated between the last
two steps, so the view moves smoothly at the frame rate even at 1× (a 0.1 s control period).
Rendering is a callback (`Frame` in, nothing out): the app draws it into the viser scene inside
one ``server.atomic()`` block. The player knows nothing of viser, so tests drive it directly.

World edits reach the env through ``env.unwrapped.set_world`` between two steps (the robot stays
where it is), which is how dragging an obstacle into the robot's path works while it drives.
When an episode ends the outcome is counted, shown for ``OUTCOME_HOLD_S`` and a new one starts.

`Player.replay` plays one recorded episode (a stress-map cell: its start, goal and actions) and
then hands the robot back to the policy; an edit or a new policy ends a replay at once.
`Player.watch` registers a listener called with every step (the episode inspector's record).

**The robot must fit.** lab.sim refuses to start an episode at a fixed start or goal closer to
a wall or an obstacle than the robot's radius, so a world that fits the burger (0.105 m) may
not fit the waffle_pi (0.19 m). The player never lets that break playback: a checkpoint whose
robot does not fit is refused (`Player.set_policy`), and the editor asks `Player.check_world`
before every edit, so an edit that leaves the driving robot no room is refused too. Both raise
a ``WorldError`` that names the start (or goal), the robot and its radius, and what to do.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from lab.sim import DEFAULT_SPEC, NavEnv, NavSpec, World, WorldError
from lab.ui.robot_fit import started_env
from lab.ui.shapes import obstacle_pose

log = logging.getLogger(__name__)

FRAME_HZ = 30.0
OUTCOME_HOLD_S = 1.0
SPEEDS = (1.0, 10.0)
OUTCOMES = ("goal", "collision", "timeout")


#: ``listener(action, reward, info)`` after each step; ``action`` None: an episode began
#: (``info`` is its reset info). Called in the playback thread under the player's lock.
StepListener = Callable[[np.ndarray | None, float, dict[str, Any]], None]


class ActsOnObs(Protocol):
    """Anything with ``act(obs) -> action`` (a lab.algos Policy, a scripted controller)."""

    def act(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass
class Frame:
    """What the view shows for one frame."""

    pose: tuple[float, float, float]  # where the robot is drawn (between two steps' poses)
    ranges: np.ndarray  # the last step's LiDAR scan, taken at scan_pose
    beam_angles: np.ndarray
    radius: float
    range_limits: tuple[float, float]
    step: int
    new_episode: bool = False  # first frame of an episode: clear the trail, move the markers
    start: dict[str, float] | None = None
    goal: dict[str, float] | None = None
    goal_radius: float = DEFAULT_SPEC.goal_radius
    outcome: str | None = None  # set on the frame an episode ended
    world: dict[str, Any] | None = None  # a procedural world's fresh layout, on new_episode
    obstacle_poses: list[tuple[float, float, float]] | None = None  # moving obstacles
    counts: dict[str, int] = field(default_factory=dict)
    scan_pose: tuple[float, float, float] | None = None  # the step's pose (None: pose)
    forced: bool = False  # a user's Step / Reset, or the first frame: drawn whatever the pace


class Player:
    """Drives a policy in a NavEnv in its own thread and renders frames through a callback."""

    def __init__(
        self,
        world: World,
        render: Callable[[Frame], None],
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self._render = render
        self._lock = threading.RLock()
        self._env_kwargs = dict(env_kwargs or {})
        self._world = world
        self._env = NavEnv(world=world, **self._env_kwargs)
        self._policy: ActsOnObs | None = None
        self.policy_name = "none"
        self.speed = 1.0
        self.playing = False
        self.counts = dict.fromkeys(OUTCOMES, 0)
        self._episode_seed = 0
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._hold_until = 0.0
        self._listeners: list[StepListener] = []
        self._script: list[np.ndarray] | None = None  # a replay's actions, next first
        self._episode: tuple[dict[str, float], dict[str, float]] | None = None
        self._reset_env()

    # --- control (called from UI handlers, any thread) -----------------------------------

    def start(self) -> None:
        """Draw the current frame and start the playback thread (idempotent)."""
        with self._lock:
            self._emit(alpha=1.0, forced=True)
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="lab-playback", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop the playback thread and wait for it."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def set_policy(
        self, policy: ActsOnObs | None, name: str, env_kwargs: dict[str, Any] | None = None
    ) -> None:
        """Drive with ``policy`` from now on; new ``env_kwargs`` (robot, LiDAR...) rebuild the
        env and start a new episode, otherwise the robot carries on where it is.

        A rebuild that fails refuses the whole change: typically a checkpoint whose robot does
        not fit at the world's fixed start (a waffle_pi, 0.19 m, where only the burger's
        0.105 m fits; then a ``WorldError`` saying what to do, `started_env`), or any other
        error building or resetting the new env. It raises and the player keeps driving the
        previous policy, robot, env and episode exactly as before: loading is all or nothing,
        so playback never ends up with an env it cannot reset.
        """
        with self._lock:
            if env_kwargs is not None and env_kwargs != self._env_kwargs:
                kwargs, seed = dict(env_kwargs), self._episode_seed + 1
                env, obs, info = started_env(self._world, kwargs, seed)  # raises: no change
                self._env, self._env_kwargs = env, kwargs
                self._begin_episode(seed, obs, info)
            self._policy, self.policy_name = policy, name
            self._script = None

    def check_world(self, world: World) -> None:
        """Raise a ``WorldError`` (`started_env`) if the robot that drives now could not start
        its next episode in ``world`` (a fixed start or goal it does not fit at); nothing
        changes. The app's `WorldDoc` asks before every edit, so no edit can break playback."""
        with self._lock:
            kwargs, seed = dict(self._env_kwargs), self._episode_seed + 1
        started_env(world, kwargs, seed)

    @property
    def policy(self) -> ActsOnObs | None:
        """The policy driving now (None: the robot stands still)."""
        return self._policy

    def set_world(self, world: World) -> None:
        """Apply an edited world between two steps; the robot keeps its place. A moved fixed
        goal restarts the episode from where the robot stands, so it heads for the new goal;
        where no episode can start there (against the wall it just hit, or under an obstacle
        dragged onto it), from the world's start instead."""
        with self._lock:
            goal_moved = world.goal is not None and world.goal != self._world.goal
            self._script = None  # a replay's actions belong to the world before the edit
            self._world = world
            self._env.unwrapped.set_world(world)
            if goal_moved:
                x, y, yaw = self._pose()
                try:
                    self._reset_env(
                        {"start": {"x": x, "y": y, "yaw": yaw}, "goal": world.goal.to_dict()}
                    )
                except WorldError:
                    self._reset_env()

    def play(self) -> None:
        """Run (or continue) in real time × speed."""
        self.playing = True
        self._wake.set()

    def pause(self) -> None:
        """Freeze the robot where it is."""
        self.playing = False

    def set_speed(self, speed: float) -> None:
        """Playback speed, clipped to 1×–10×."""
        self.speed = float(min(max(speed, SPEEDS[0]), SPEEDS[1]))

    def step_once(self) -> None:
        """Take exactly one env step (for the Step button while paused)."""
        with self._lock:
            self._advance(1)
            self._emit(alpha=1.0, forced=True)

    def reset_episode(self) -> None:
        """Start a new episode now."""
        with self._lock:
            self._reset_env()
            self._emit(alpha=1.0, forced=True)

    def replay(self, start: dict[str, float], goal: dict[str, float], actions: np.ndarray) -> None:
        """Play the recorded episode from ``start`` to ``goal`` with ``actions`` (lab.server's
        stress map keeps them: the env then repeats that episode exactly), then go on with the
        policy. A start or goal the robot does not fit at raises and changes nothing."""
        with self._lock:
            self._reset_env({"start": dict(start), "goal": dict(goal)})
            self._script = [np.asarray(a, dtype=np.float32) for a in actions]
            self._emit(alpha=1.0)
        self.play()

    @property
    def replaying(self) -> bool:
        """Whether a recorded episode is playing (`replay`)."""
        return self._script is not None

    def watch(self, listener: StepListener) -> None:
        """Call ``listener`` with every step and every new episode (`StepListener`), starting
        now with the episode playing (as if it began where the robot is)."""
        with self._lock:
            self._listeners.append(listener)
            listener(None, 0.0, self._info)

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The NavEnv settings playback uses (the driving checkpoint's: robot, LiDAR...)."""
        with self._lock:
            return dict(self._env_kwargs)

    @property
    def nav_spec(self) -> NavSpec:
        """The full settings of the env playback drives (``env_kwargs`` over the defaults)."""
        with self._lock:
            return self._env.unwrapped.nav_spec

    @property
    def episode(self) -> tuple[dict[str, float], dict[str, float]]:
        """(start, goal) of the episode playing now: its pose dict and goal dict."""
        with self._lock:
            assert self._episode is not None
            return dict(self._episode[0]), dict(self._episode[1])

    def reset_counts(self) -> None:
        """Zero the goal / collision / timeout counters."""
        with self._lock:
            self.counts = dict.fromkeys(OUTCOMES, 0)

    @property
    def step(self) -> int:
        """Steps taken in the current episode."""
        return self._step

    @property
    def robot_radius(self) -> float:
        """The radius (m) of the robot being played: the loaded checkpoint's, else the env's
        default robot."""
        return float(self._env.unwrapped.robot.radius)

    @property
    def env(self) -> NavEnv:
        """The env being played (tests read its world and pose)."""
        return self._env

    # --- the loop --------------------------------------------------------------------------

    def _loop(self) -> None:
        period = 1.0 / FRAME_HZ
        last = time.monotonic()
        while not self._stop.is_set():
            if not self.playing:
                self._wake.wait(0.2)
                self._wake.clear()
                last = time.monotonic()
                continue
            now = time.monotonic()
            elapsed, last = min(now - last, 0.25), now
            try:
                with self._lock:
                    self._tick(elapsed, now)
            except Exception:  # a bad edit or policy must not kill playback: log and pause
                log.exception("playback stopped")
                self.playing = False
            time.sleep(max(0.0, period - (time.monotonic() - now)))

    def _tick(self, elapsed: float, now: float) -> None:
        if now < self._hold_until:
            return
        if self._ended:
            self._reset_env()
            self._emit(alpha=1.0)
            return
        self._sim_time += elapsed * self.speed
        dt = self._dt
        steps = int(self._sim_time // dt)
        self._sim_time -= steps * dt
        if steps:
            self._advance(steps)
        if self._ended:
            self._hold_until = now + OUTCOME_HOLD_S
            self._emit(alpha=1.0)
        else:
            self._emit(alpha=self._sim_time / dt)

    def _advance(self, steps: int) -> None:
        for _ in range(steps):
            if self._ended:
                return
            self._prev_pose = self._pose()
            action = self._action()
            self._obs, reward, terminated, truncated, self._info = self._env.step(action)
            self._step += 1
            for listener in self._listeners:
                listener(action, float(reward), self._info)
            if terminated or truncated:
                outcome = self._info.get("outcome") or ("timeout" if truncated else "collision")
                self._ended = outcome
                self.counts[outcome] = self.counts.get(outcome, 0) + 1

    def _action(self) -> np.ndarray:
        if self._script:
            return self._script.pop(0)
        if self._policy is None:
            return np.array([-1.0, 0.0], dtype=np.float32)  # v = v_min (standing), ω = 0
        return np.asarray(self._policy.act(self._obs), dtype=np.float32).reshape(-1)

    def _reset_env(self, options: dict[str, Any] | None = None) -> None:
        """Start a new episode; a reset the env refuses raises and changes nothing."""
        seed = self._episode_seed + 1
        obs, info = self._env.reset(seed=seed, options=options)
        self._begin_episode(seed, obs, info)

    def _begin_episode(self, seed: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        self._episode_seed, self._obs, self._info = seed, obs, info
        self._script = None  # a replay is one episode; replay() sets it after the reset
        x, y, yaw = self._pose()
        gx, gy = self._env.unwrapped.goal
        self._episode = ({"x": x, "y": y, "yaw": yaw}, {"x": float(gx), "y": float(gy)})
        self._step = 0
        self._ended: str | None = None
        self._sim_time = 0.0
        self._prev_pose = self._pose()
        self._new_episode = True
        self._hold_until = 0.0
        for listener in self._listeners:
            listener(None, 0.0, info)

    # --- rendering -------------------------------------------------------------------------

    @property
    def _dt(self) -> float:
        return float(self.nav_spec.dt)

    def _pose(self) -> tuple[float, float, float]:
        x, y, yaw = self._env.unwrapped.pose
        return float(x), float(y), float(yaw)

    def _emit(self, alpha: float, forced: bool = False) -> None:
        env = self._env.unwrapped
        (x0, y0, a0), (x1, y1, a1) = self._prev_pose, self._pose()
        da = math.remainder(a1 - a0, 2 * math.pi)
        pose = (x0 + (x1 - x0) * alpha, y0 + (y1 - y0) * alpha, a0 + da * alpha)
        frame = Frame(
            pose=pose,
            ranges=np.asarray(self._info["ranges"]),
            beam_angles=np.asarray(env.beam_angles),
            radius=float(env.robot.radius),
            range_limits=self.nav_spec.range_limits,
            step=self._step,
            outcome=self._ended if alpha == 1.0 else None,
            counts=dict(self.counts),
            goal_radius=float(self.nav_spec.goal_radius),
            scan_pose=(x1, y1, a1),
            forced=forced,
        )
        world = env.world
        if self._new_episode:
            self._new_episode = False
            frame.new_episode = True
            fixed = self._world.start
            frame.start = fixed.to_dict() if fixed is not None else {"x": x1, "y": y1, "yaw": a1}
            gx, gy = env.goal  # not from the observation, whose layout the config chooses
            frame.goal = {"x": float(gx), "y": float(gy)}
            if world.procedural:
                frame.world = world.to_dict()
        if world.moving:
            frame.obstacle_poses = [obstacle_pose(ob.to_dict()) for ob in env.current_obstacles()]
        self._render(frame)
