"""lab.algos — DDPG, TD3, SAC and PPO in torch, for any Gymnasium env with Box spaces.

Generic: nothing here knows about navigation, files or the UI. See docs/INTERFACES.md::

    envs = gymnasium.make_vec("Pendulum-v1", num_envs=4, vectorization_mode="sync")
    agent = make_agent("sac", envs.single_observation_space, envs.single_action_space,
                       num_envs=4, seed=0, learning_rate=1e-3)
    agent.learn(envs, 20_000, callback=lambda step: None)   # LoopStep after every vector step
    torch.save(agent.state_dict(), "sac.pt")                 # resumable, weights_only-safe
    actions = agent.policy().act(obs)                        # stand-alone deterministic policy

Layout: ``networks`` (actors, critic ensemble), ``buffers``, ``noise``, ``normalize`` are the
swappable components; ``ddpg``/``td3``/``sac``/``ppo`` hold one learning step each;
``offpolicy``/``base``/``loop`` are the shared plumbing; ``policy`` is the exported policy;
``seed_group`` (off-policy) and ``ppo_seeds`` (PPO) train S seeds of one experiment as one
batched learner (``make_seed_group`` picks the group).
"""

import torch

from lab.algos.base import Agent, LoopStep
from lab.algos.buffers import ReplayBuffer, RolloutBuffer
from lab.algos.ddpg import DDPG
from lab.algos.devices import resolve_device
from lab.algos.networks import (
    CriticEnsemble,
    DeterministicActor,
    GaussianActorCritic,
    SquashedGaussianActor,
)
from lab.algos.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from lab.algos.policy import Policy, load_policy_state
from lab.algos.ppo import PPO
from lab.algos.ppo_seeds import PPOSeedGroup
from lab.algos.registry import ALGORITHMS, make_agent
from lab.algos.sac import SAC
from lab.algos.seed_group import BATCHED_ALGORITHMS, NonFiniteLoss, SeedGroup, make_seed_group
from lab.algos.td3 import TD3

# Small MLPs run fastest single-threaded; parallelism comes from running several processes.
torch.set_num_threads(1)

__all__ = [
    "ALGORITHMS",
    "BATCHED_ALGORITHMS",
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
    "NonFiniteLoss",
    "OrnsteinUhlenbeckNoise",
    "PPOSeedGroup",
    "Policy",
    "ReplayBuffer",
    "RolloutBuffer",
    "SeedGroup",
    "SquashedGaussianActor",
    "load_policy_state",
    "make_agent",
    "make_seed_group",
    "resolve_device",
]
