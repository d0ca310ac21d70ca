"""lab.sim — an exact, batched 2-D navigation simulator with analytic LiDAR and Gymnasium envs.

``NavEnv`` is registered as ``lab/MaplessNav-v0`` (``gymnasium.make``) and ``NavVecEnv`` as its
vector entry point (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``). The
registered episode limit, 500 steps, is the env's own ``max_episode_steps``; the spec's TimeLimit
of the same length makes it visible to tools that read ``env.spec.max_episode_steps``. Every
truncation reports ``info["outcome"] == "timeout"``: the env's own limit, ``gymnasium.make``'s
``max_episode_steps`` and a ``gymnasium.wrappers.TimeLimit`` of your own around the env or its
wrappers (the env sees it coming, ``lab.sim.time_limit``). For other wrappers that truncate, wrap
``TimeoutOutcome`` outside them.
"""

from gymnasium.envs.registration import register, registry

from lab.sim.env import NavEnv, TimeoutOutcome
from lab.sim.episodes import free_points
from lab.sim.lidar import LidarSpec
from lab.sim.nav_spec import DEFAULT_SPEC, NavSpec
from lab.sim.observation import (
    GOAL_RANGE,
    OBS_VERSION,
    OBS_VERSIONS,
    ObservationSpec,
    observation_size,
)
from lab.sim.planning import shortest_path_length
from lab.sim.rewards import REWARD_PRESETS, REWARD_TERMS, RewardSpec
from lab.sim.robot import ROBOTS, RobotSpec
from lab.sim.shapes import (
    Arena,
    Box,
    Circle,
    Point,
    Polygon,
    Pose,
    Segment,
    WorldError,
    extent,
    obstacle_from_dict,
)
from lab.sim.vec_env import NavVecEnv
from lab.sim.world import World

ENV_ID = "lab/MaplessNav-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="lab.sim.env:NavEnv",
        vector_entry_point="lab.sim.vec_env:NavVecEnv",
        max_episode_steps=DEFAULT_SPEC.max_episode_steps,
    )

__all__ = [
    "DEFAULT_SPEC",
    "ENV_ID",
    "GOAL_RANGE",
    "OBS_VERSION",
    "OBS_VERSIONS",
    "REWARD_PRESETS",
    "REWARD_TERMS",
    "ROBOTS",
    "Arena",
    "Box",
    "Circle",
    "LidarSpec",
    "NavEnv",
    "NavSpec",
    "NavVecEnv",
    "ObservationSpec",
    "Point",
    "Polygon",
    "Pose",
    "RewardSpec",
    "RobotSpec",
    "Segment",
    "TimeoutOutcome",
    "World",
    "WorldError",
    "extent",
    "free_points",
    "observation_size",
    "obstacle_from_dict",
    "shortest_path_length",
]
