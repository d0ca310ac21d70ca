"""lab.algos — DDPG, TD3, SAC and PPO in torch, for any Gymnasium env with Box spaces.

Generic: nothing here knows about navigation, files or the UI. See docs/INTERFACES.md.
"""

import torch

from lab.algos.base import Agent, LoopStep
from lab.algos.buffers import ReplayBuffer, RolloutBuffer
from lab.algos.ddpg import DDPG
from lab.algos.networks import (
    CriticEnsemble,
    DeterministicActor,
    GaussianActorCritic,
    SquashedGaussianActor,
)
from lab.algos.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from lab.algos.policy import Policy, load_policy_state
from lab.algos.ppo import PPO
from lab.algos.registry import ALGORITHMS, make_agent
from lab.algos.sac import SAC
from lab.algos.td3 import TD3

# Small MLPs run fastest single-threaded; parallelism comes from running several processes.
torch.set_num_threads(1)

__all__ = [
    "ALGORITHMS",
    "DDPG",
    "PPO",
    "SAC",
    "TD3",
    "Agent",
    "CriticEnsemble",
    "DeterministicActor",
    "GaussianActorCritic",
    "GaussianNoise",
    "LoopStep",
    "OrnsteinUhlenbeckNoise",
    "Policy",
    "ReplayBuffer",
    "RolloutBuffer",
    "SquashedGaussianActor",
    "load_policy_state",
    "make_agent",
]
