"""lab.sim — an exact, batched 2-D navigation simulator with analytic LiDAR and Gymnasium envs.

``NavEnv`` is registered as ``lab/MaplessNav-v0``. Through ``gymnasium.make`` the episode limit
is Gymnasium's TimeLimit (``max_episode_steps``, default 500) and a small wrapper reports its
truncations as ``info["outcome"] == "timeout"``.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from lab.sim.env import NavEnv
from lab.sim.episodes import free_points
from lab.sim.lidar import LidarSpec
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
        max_episode_steps=500,
        kwargs={"max_episode_steps": None},
        additional_wrappers=(WrapperSpec("TimeoutOutcome", "lab.sim.env:TimeoutOutcome", {}),),
    )

__all__ = [
    "ENV_ID",
    "REWARD_PRESETS",
    "REWARD_TERMS",
    "ROBOTS",
    "Arena",
    "Box",
    "Circle",
    "LidarSpec",
    "NavEnv",
    "NavVecEnv",
    "Point",
    "Polygon",
    "Pose",
    "RewardSpec",
    "RobotSpec",
    "Segment",
    "World",
    "WorldError",
    "extent",
    "free_points",
    "obstacle_from_dict",
    "shortest_path_length",
]
