"""Names → agent classes, and the one-call constructor the engine uses."""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces

from lab.algos.base import Agent
from lab.algos.ddpg import DDPG
from lab.algos.ppo import PPO
from lab.algos.sac import SAC
from lab.algos.td3 import TD3

ALGORITHMS: dict[str, type[Agent]] = {"ddpg": DDPG, "td3": TD3, "sac": SAC, "ppo": PPO}


def make_agent(
    name: str,
    observation_space: spaces.Box,
    action_space: spaces.Box,
    *,
    num_envs: int = 1,
    seed: int = 0,
    device: str | torch.device = "cpu",
    **hparams: Any,
) -> Agent:
    """Build agent ``name`` with its defaults (``ALGORITHMS[name].defaults``) overridden by
    ``hparams``; components (``actor=``, ``critic=``, ``buffer=``, ``noise=``, ``model=``) may
    be passed the same way. ``device`` ("cpu", "cuda", "cuda:1", a torch.device) is where
    the networks run (``Agent.to``)."""
    if name not in ALGORITHMS:
        raise ValueError(f"algorithm: unknown {name!r}; choose from {sorted(ALGORITHMS)}")
    agent = ALGORITHMS[name](
        observation_space, action_space, num_envs=num_envs, seed=seed, **hparams
    )
    return agent if torch.device(device).type == "cpu" else agent.to(device)
