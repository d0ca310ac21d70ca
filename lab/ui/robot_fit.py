"""Whether the robot that drives can start an episode in a world, said the way a user needs it.

lab.sim refuses to start an episode at a fixed start or goal closer to a wall or an obstacle
than the robot's radius. `started_env` builds and resets the env playback would use and, where
lab.sim refuses, tells which robot does not fit and what to do (lab/ui/playback.py's
"The robot must fit").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.sim import ROBOTS, NavEnv, World, WorldError


def started_env(
    world: World, env_kwargs: dict[str, Any], seed: int
) -> tuple[NavEnv, np.ndarray, dict[str, Any]]:
    """A NavEnv of ``env_kwargs`` in ``world``, reset with ``seed`` (its first observation and
    info): proof that its robot can start an episode there. Where lab.sim refuses, the
    ``WorldError`` is told the way the lab's user needs it: its message (which names the start
    or goal and the radius) goes on with which robot does not fit and what to do about it."""
    env = NavEnv(world=world, **env_kwargs)
    try:
        obs, info = env.reset(seed=seed)
    except WorldError as err:
        radius = env.unwrapped.robot.radius
        robot = env_kwargs.get("robot")
        if not isinstance(robot, str):  # NavEnv's default robot, or a RobotSpec: name it by size
            robot = next((n for n, spec in ROBOTS.items() if spec.radius == radius), "")
        who = f"the {robot} robot" if robot else "the robot"
        place = str(err).partition(":")[0]  # "start", "goal", "world"...
        todo = (
            f"move the {place} or turn on random start/goal"
            if place in ("start", "goal")
            else "make room in the world"
        )
        raise WorldError(f"{err}; {who} (radius {radius:g} m) does not fit there: {todo}") from err
    return env, obs, info
