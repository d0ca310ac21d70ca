"""``NavEnv`` — mapless navigation of a differential-drive robot with a 2-D LiDAR."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from lab.sim.core import OUTCOMES
from lab.sim.kernels import OUT_COLLISION, OUT_GOAL, OUT_NONE, OUT_TIMEOUT
from lab.sim.nav_spec import DEFAULT_SPEC, NavSpec
from lab.sim.observation import ObservationSpec, observation_size
from lab.sim.render import draw_env
from lab.sim.rewards import TERM_NAMES, RewardSpec
from lab.sim.robot import RobotSpec
from lab.sim.time_limit import time_limit_truncates
from lab.sim.world import World

_OPTION_KEYS = {"start", "goal", "world"}


def observation_space(
    beams: int, previous_action: bool = True, previous_scan: bool = False
) -> gym.spaces.Box:
    """Box of the observation layout documented on NavEnv (n + 5 entries; 2 fewer without
    the previous action, n more with the previous scan)."""
    signed = 4 if previous_action else 2  # sin, cos of the bearing and the previous action
    low = np.concatenate(
        [np.zeros(beams + 1), -np.ones(signed), np.zeros(beams if previous_scan else 0)]
    ).astype(np.float32)
    size = observation_size(beams, previous_action, previous_scan)
    return gym.spaces.Box(low, np.ones(size, dtype=np.float32), dtype=np.float32)


def action_space() -> gym.spaces.Box:
    return gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


class NavEnv(gym.Env):
    """Drive a TurtleBot3-like robot to a goal through a walled arena, seeing only a LiDAR.

    ## Action space
    ``Box(-1, 1, (2,), float32)``: a[0] maps linearly onto the linear velocity
    [v_min, v_max] (v_min = 0, or −v_max with ``allow_reverse``), a[1] onto the angular velocity
    [−ω_max, ω_max]. Out-of-range actions are clipped; a non-finite action (NaN, inf) is a
    ValueError naming it. The robot drives the exact arc of constant (v, ω) for ``dt`` seconds.

    ## Observation space
    ``Box(float32, (n + 5,))`` for n beams, every entry in [0, 1] or [−1, 1]
    (``(n + 3,)`` with ``previous_action=False``, which leaves the last two entries out):

    | index    | meaning                                                    | range   |
    |----------|------------------------------------------------------------|---------|
    | 0..n−1   | LiDAR range / range_max, beam i at ``beam_angles[i]``      | [0, 1]  |
    | n        | min(goal distance / goal_range, 1) (see below)             | [0, 1]  |
    | n+1, n+2 | sin, cos of the goal bearing in the robot frame            | [−1, 1] |
    | n+3, n+4 | previous action (a0, a1) as applied (clipped); 0 at reset  | [−1, 1] |
    |          | (only with ``previous_action=True``, the default)          |         |
    | then n   | the previous step's range / range_max, beam by beam; the   | [0, 1]  |
    |          | current ones again at reset (only with ``previous_scan``)  |         |

    Beams start at the robot's centre; 360° scans put beam 0 straight ahead and go
    counter-clockwise at 2π·i/n. Readings are clipped to [range_min, range_max]; a beam that
    hits nothing reads range_max; noise (``lidar_noise_std``) is added to hits only.

    Goal encoding (observation spec version 2, ``obs_version=2``, the default): the distance
    is divided by the fixed ``goal_range`` (default 5 m, about the thesis arena's diagonal) and
    clipped to 1, so no feature depends on the arena: a goal 8 m away in a large hall reads 1
    and its bearing still points at it. Version 1 (``obs_version=1``, what checkpoints trained
    before versioned specs use) divides by the current arena's diagonal instead.
    ``env.observation_spec`` (``lab.sim.ObservationSpec``) describes the layout, the beam
    angles, the range clip and the goal scale; checkpoints record it.

    ## Rewards
    A weighted sum of named terms (``lab.sim.REWARD_TERMS``): ``reward`` is a preset name
    (``thesis``, ``sparse``, ``cimurs``, ``progress_time``, ``default``, ``geodesic``) or a dict
    of weights. A terminal step pays only its terminal term; d_{t−1} restarts every episode.
    ``path_progress`` (in ``geodesic``) measures progress along the shortest path around the
    static obstacles (moving ones ignored), from a distance field built at each reset (~1 ms;
    only when it weighs) — privileged shaping for training, not part of the observation.

    ## Starting state
    The world's start and goal, or ``options["start"]``/``options["goal"]`` in ``reset``;
    missing ones are sampled from the env's RNG, collision-free with 0.1 m clearance and
    at least 1 m apart. Procedural worlds (``random``) get a fresh layout each reset.

    ## Episode end
    ``terminated`` when the robot is within ``goal_radius`` of the goal or its footprint
    touches an obstacle or wall (exact geometry, the same shapes the rays see; a collision
    wins over reaching the goal); ``truncated`` after ``max_episode_steps``, or when a
    ``gymnasium.wrappers.TimeLimit`` around the env (yours, ``gymnasium.make``'s) truncates:
    every such step reports ``info["outcome"] = "timeout"`` (lab.sim.time_limit). Contact is checked
    at the end of each step and every half robot radius along the arc, so a long ``dt`` cannot
    tunnel through a thin wall. Moving obstacles do not dodge the robot: being hit is a
    collision too.

    ## Info
    ``outcome`` ("goal", "collision", "timeout" or None), ``ranges`` (float32[n], metres),
    ``path_length`` (m driven), ``shortest_path`` (m, the collision-free optimum from start to
    goal for this robot's radius, ignoring moving obstacles; nan with
    ``shortest_path=False``), ``distance_to_goal``, ``pose`` (x, y, yaw), ``reward_terms``.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns a top-down uint8[H, W, 3] frame (the
    longer side 480 px): arena, obstacles where they are now, goal disc, LiDAR rays, the path
    so far and the robot with its heading; ``metadata["render_fps"]`` is 1/dt (real time), so
    ``gymnasium.wrappers.RecordVideo`` and SB3's ``VecVideoRecorder`` play it at true speed.

    ## Arguments
    ``world`` (preset name, JSON path, dict or World), ``robot`` ("burger", "waffle_pi" or
    a RobotSpec), ``lidar_beams``, ``lidar_fov`` (rad), ``lidar_range`` (min, max) m,
    ``lidar_noise_std`` m, ``reward``, ``max_episode_steps`` (None: no limit), ``dt`` s,
    ``goal_radius`` m, ``allow_reverse``, ``shortest_path`` (plan the optimum each reset),
    ``previous_action`` (append the previous action to the observation), ``previous_scan``
    (default False; append the previous step's scan, so motion is visible), ``obs_version``
    (1 or 2, the goal encoding above), ``goal_range`` (m, in (0, 1000]; version 2's scale),
    ``speed_error`` (a fraction in [0, 0.5], default 0: each step the driven v and ω are the
    command times independent factors uniform in [1 − e, 1 + e], an evaluation perturbation),
    ``randomize_perturbations`` (default False; True: each episode draws its noise σ from
    U[0, lidar_noise_std] and its speed error from U[0, speed_error], for robust training),
    ``render_mode`` (None or "rgb_array").
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        world: str | Path | Mapping[str, Any] | World = "cluttered",
        robot: str | RobotSpec = DEFAULT_SPEC.robot,
        lidar_beams: int = DEFAULT_SPEC.lidar_beams,
        lidar_fov: float = DEFAULT_SPEC.lidar_fov,
        lidar_range: tuple[float, float] = DEFAULT_SPEC.lidar_range,
        lidar_noise_std: float = DEFAULT_SPEC.lidar_noise_std,
        reward: str | Mapping[str, float] | RewardSpec = DEFAULT_SPEC.reward,
        max_episode_steps: int | None = DEFAULT_SPEC.max_episode_steps,
        dt: float = DEFAULT_SPEC.dt,
        goal_radius: float = DEFAULT_SPEC.goal_radius,
        allow_reverse: bool = DEFAULT_SPEC.allow_reverse,
        shortest_path: bool = True,
        previous_action: bool = DEFAULT_SPEC.previous_action,
        obs_version: int = DEFAULT_SPEC.obs_version,
        goal_range: float = DEFAULT_SPEC.goal_range,
        speed_error: float = DEFAULT_SPEC.speed_error,
        randomize_perturbations: bool = DEFAULT_SPEC.randomize_perturbations,
        previous_scan: bool = DEFAULT_SPEC.previous_scan,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode: must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.nav_spec = NavSpec(
            robot=robot,
            allow_reverse=allow_reverse,
            lidar_beams=lidar_beams,
            lidar_fov=lidar_fov,
            lidar_range=lidar_range,
            lidar_noise_std=lidar_noise_std,
            reward=reward,
            max_episode_steps=max_episode_steps,
            dt=dt,
            goal_radius=goal_radius,
            previous_action=previous_action,
            obs_version=obs_version,
            goal_range=goal_range,
            speed_error=speed_error,
            randomize_perturbations=randomize_perturbations,
            previous_scan=previous_scan,
        )
        self.sim = self.nav_spec.build_sim(1, shortest_path)
        self.sim.worlds[0] = World.resolve(world)
        self.observation_space = observation_space(
            self.sim.lidar.beams, previous_action, previous_scan
        )
        self.action_space = action_space()
        self.beam_angles = self.sim.angles.astype(np.float32)
        self.metadata = {**self.metadata, "render_fps": 1.0 / float(dt)}  # real time
        self._action = np.zeros((1, 2))
        self._active = np.ones(1, dtype=np.bool_)
        self._path: list[tuple[float, float]] = []  # this episode's positions, for render()

    @property
    def world(self) -> World:
        """The world being simulated (this episode's layout for procedural worlds)."""
        return self.sim.episode_worlds[0] or self.sim.worlds[0]

    @world.setter
    def world(self, world: World) -> None:
        self.set_world(world)

    @property
    def observation_spec(self) -> ObservationSpec:
        """What each observation entry means (lab.sim.observation), as checkpoints record it."""
        return self.sim.observation_spec()

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.sim.pose(0)

    @property
    def goal(self) -> tuple[float, float]:
        """This episode's goal (x, y)."""
        return self.sim.goal(0)

    @property
    def robot(self) -> RobotSpec:
        return self.sim.robot

    def set_world(self, world: str | Path | Mapping[str, Any] | World) -> None:
        """Swap the world between steps, keeping the robot and goal where they are."""
        self.sim.set_world(0, World.resolve(world))

    def current_obstacles(self) -> list:
        """Obstacles where they are now (moving ones displaced)."""
        return self.sim.current_obstacles(0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - _OPTION_KEYS
        if unknown:
            raise ValueError(f"options.{sorted(unknown)[0]}: unknown; allowed {_OPTION_KEYS}")
        self.sim.reset_envs([0], [self.np_random], options)
        self._path = [self.pose[:2]]
        return self.sim.obs[0].copy(), self._info(None)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        sim = self.sim
        if sim.episode_worlds[0] is None:
            raise gym.error.ResetNeeded("reset() must be called before step()")
        self._action[0] = check_actions(action, (2,))
        sim.step(self._action, self._active, [self.np_random])
        if self.render_mode is not None:
            self._path.append(self.pose[:2])
        code = int(sim.outcomes[0])
        if code == OUT_NONE and time_limit_truncates(self):
            code = OUT_TIMEOUT  # a TimeLimit around the env ends the episode now: a timeout
        return (
            sim.obs[0].copy(),
            float(sim.rewards[0]),
            code in (OUT_GOAL, OUT_COLLISION),
            code == OUT_TIMEOUT,
            self._info(OUTCOMES[code]),
        )

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: a top-down uint8[H, W, 3] image of the arena,
        the obstacles where they are now (moving ones orange), the goal disc, the LiDAR rays
        as measured, the path driven this episode and the robot with its heading. Else None."""
        if self.render_mode is None:
            return None
        if self.sim.episode_worlds[0] is None:
            raise gym.error.ResetNeeded("reset() must be called before render()")
        return draw_env(self.sim, 0, self.world, self._path)

    def _info(self, outcome: str | None) -> dict[str, Any]:
        sim = self.sim
        return {
            "outcome": outcome,
            "ranges": sim.ranges[0].copy(),
            "path_length": sim.path_length(0),
            "shortest_path": float(sim.shortest[0]),
            "distance_to_goal": sim.distance_to_goal(0),
            "pose": sim.pose(0),
            "reward_terms": dict(zip(TERM_NAMES, sim.terms[0].tolist(), strict=True)),
        }


def check_actions(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``action`` as float64 of ``shape``, or a ValueError naming it when it has the wrong
    size or a non-finite entry (NaN would poison the pose, every later reward and a replay
    buffer; the clipping that bounds finite actions cannot repair it)."""
    a = np.asarray(action, dtype=np.float64)
    if a.size != math.prod(shape):
        raise ValueError(f"action: expected {math.prod(shape)} numbers, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action: must be finite, got {np.array2string(a.reshape(-1))}")
    return a.reshape(shape)


class TimeoutOutcome(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Reports ``info["outcome"] = "timeout"`` for any truncation that the env itself did not
    explain. A ``TimeLimit``'s truncations need no wrapper (the env foresees them,
    lab.sim.time_limit); put this one outside any other wrapper that truncates. Records its
    (no) arguments, so a spec that lists it can be remade."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if truncated and not terminated and info.get("outcome") is None:
            info["outcome"] = "timeout"
        return obs, reward, terminated, truncated, info
