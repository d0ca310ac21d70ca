"""The interface every agent shares: act, learn, state_dict / load_state_dict, policy.

Plumbing common to all algorithms lives here — hyper-parameter handling, seeding, the RNG,
cloning state for checkpoints, the policy export — so each algorithm module holds only its
learning step.
"""

from __future__ import annotations

import copy
import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch import nn

from lab.algos.loop import EnvLoop, Transition
from lab.algos.normalize import RunningMeanStd
from lab.algos.optim import FusedAdam
from lab.algos.policy import Policy
from lab.algos.precision import float32_copy
from lab.algos.spaces import ActionScaler, box_dims


@dataclass
class LoopStep:
    """What ``learn`` hands its callback after every vector step.

    ``obs`` are the observations the ``actions`` were taken in (env bounds); ``rewards``,
    ``terminated``, ``truncated`` and ``infos`` are the vector env's output, untouched.
    ``valid`` (``[B]`` bool) is False where the step was no transition of an episode — a
    NEXT_STEP autoreset step, whose action was ignored and whose reward is 0 — as the
    `~lab.algos.loop.EnvLoop` found it under either autoreset mode: count episode lengths and
    returns over it, never re-derive it. ``metrics`` holds losses from updates made during this
    step ({} if none). ``checkpointable`` is True when ``agent.state_dict()`` taken now
    continues bit-exactly after ``load_state_dict``: at every step for all four algorithms (PPO
    saves its partial rollout in its state); an algorithm that cannot save mid-way says False.
    """

    step: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    valid: np.ndarray
    infos: dict[str, Any]
    metrics: dict[str, float]
    checkpointable: bool

    @classmethod
    def of(
        cls, step: int, transition: Transition, metrics: dict[str, float], *, checkpointable: bool
    ) -> LoopStep:
        """The callback's view of the `EnvLoop` ``transition`` after ``step`` env steps."""
        t = transition
        return cls(step, t.obs, t.actions, t.rewards, t.terminated, t.truncated, t.valid,
                   t.infos, metrics, checkpointable)  # fmt: skip


Callback = Callable[[LoopStep], bool | None]


def clone_state(obj: Any) -> Any:
    """Deep copy of a state tree, cloning tensors so later training cannot change it."""
    if isinstance(obj, torch.Tensor):
        return obj.detach().clone()
    if isinstance(obj, dict):
        return {k: clone_state(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(clone_state(v) for v in obj)
    return obj


@contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """Temporarily stop gradients into ``module``'s parameters (e.g. the critic in actor loss)."""
    params = list(module.parameters())
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def target_copy(module: nn.Module) -> nn.Module:
    """A target network: a copy of ``module`` that takes no gradients."""
    return copy.deepcopy(module).requires_grad_(False)


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging θ' ← τ θ + (1 − τ) θ'."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def make_adam(module: nn.Module, lr: float, eps: float = 1e-8) -> FusedAdam:
    """Adam with the fused multi-tensor kernel: one call updates all of a network's params."""
    return FusedAdam(module.parameters(), lr=lr, eps=eps)


class Agent(ABC):
    """Base class of all agents. Subclasses set ``name``, ``Config`` and implement the rest.

    ``hparams`` are the fields of the algorithm's ``Config`` dataclass (an unknown name raises
    ``ValueError``). ``seed`` fixes network initialisation (when the agent builds
    its own components), exploration, minibatch sampling and env resets.
    """

    name: ClassVar[str]
    Config: ClassVar[type]
    defaults: ClassVar[dict[str, Any]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "Config" in cls.__dict__:
            cls.defaults = dataclasses.asdict(cls.Config())

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        *,
        num_envs: int = 1,
        seed: int = 0,
        **hparams: Any,
    ) -> None:
        self.obs_dim, self.act_dim = box_dims(observation_space, action_space)
        self.observation_space, self.action_space = observation_space, action_space
        try:
            self.cfg = self.Config(**hparams)
        except TypeError as err:
            raise ValueError(f"{self.name}: bad hyper-parameters: {err}") from None
        if num_envs < 1:
            raise ValueError(f"num_envs: must be >= 1, got {num_envs}")
        self.num_envs = num_envs
        self.seed = seed
        self.num_steps = 0
        self.generator = torch.Generator().manual_seed(seed)  # on the CPU for every device
        self.device = torch.device("cpu")
        self.scaler = ActionScaler(action_space)
        self._loop: EnvLoop | None = None
        self._saved_loop: dict[str, Any] | None = None

    # --- acting -------------------------------------------------------------------------------
    @abstractmethod
    def _act(self, obs: torch.Tensor, deterministic: bool) -> torch.Tensor:
        """Normalised actions in [-1, 1] for raw observations (no gradient); CPU tensors in
        and out, whatever the agent's device."""

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Actions in the env's bounds for a batch of observations ``[B, obs_dim]``.

        ``deterministic=True`` uses no randomness, so calling it mid-learn (e.g. for evaluation
        in the callback) leaves training unchanged.
        """
        with torch.no_grad():
            obs_t = torch.as_tensor(np.asarray(obs, np.float32).reshape(-1, self.obs_dim))
            return self.scaler.to_env(self._act(obs_t, deterministic))

    # --- device -------------------------------------------------------------------------------
    def to(self, device: str | torch.device) -> Agent:
        """Put the networks (and their optimiser state) on ``device``; returns the agent.

        Only the networks move: buffers, normalisers, noise and the RNG stay on the CPU, the
        networks' inputs go to the device and their outputs come back, so a CPU agent runs
        exactly as before and every device draws the same random numbers. bf16 updates are
        CPU-only (they target CPUs with AMX).
        """
        device = torch.device(device)
        if device.type != "cpu" and getattr(self.cfg, "bf16", False):
            raise ValueError(f"bf16: CPU only (bfloat16 updates target CPUs), got device {device}")
        for component in self._components().values():
            if isinstance(component, nn.Module):
                component.to(device)
        self.device = device
        return self

    # --- learning -----------------------------------------------------------------------------
    @abstractmethod
    def learn(
        self,
        envs: VectorEnv,
        total_steps: int,
        callback: Callback | None = None,
        reset: bool | None = None,
    ) -> None:
        """Train until ``num_steps >= total_steps`` (env steps, all envs counted)."""

    def _env_loop(self, envs: VectorEnv, reset: bool | None) -> EnvLoop:
        """The loop to continue: the same ``envs`` as last time goes on where it stopped;
        ``reset=False`` after ``load_state_dict`` continues from the saved observation (the
        caller guarantees ``envs`` is in the saved state); otherwise the envs are reset."""
        if envs.num_envs != self.num_envs:
            raise ValueError(f"envs: agent was built for {self.num_envs} envs, got {envs.num_envs}")
        if envs.single_action_space.shape != self.action_space.shape:
            raise ValueError(
                f"envs: action space {envs.single_action_space} does not match {self.action_space}"
            )
        same = self._loop is not None and self._loop.envs is envs
        if reset is None:
            reset = not same
        if reset:
            self._loop = EnvLoop(envs)
            self._loop.reset(seed=self.seed + self.num_steps)
            self._on_envs_reset()
        elif not same:
            if self._saved_loop is None:
                raise ValueError("reset=False: no saved observation to continue from")
            self._loop = EnvLoop(envs)
            self._loop.load_state_dict(self._saved_loop)
        return self._loop

    def _on_envs_reset(self) -> None:  # noqa: B027 (a hook: most agents keep no such state)
        """Hook: the envs were just reset, so state kept per running episode is void."""

    # --- checkpoints --------------------------------------------------------------------------
    @abstractmethod
    def _components(self) -> dict[str, Any]:
        """Objects with ``state_dict``/``load_state_dict`` (networks, optimisers, noise...)."""

    def state_dict(self, include_buffer: bool = False) -> dict[str, Any]:
        """Everything needed to continue training bit-exactly (tensors and plain Python)."""
        state = {
            "algo": self.name,
            "hparams": dataclasses.asdict(self.cfg),
            "num_steps": self.num_steps,
            "seed": self.seed,
            "rng": self.generator.get_state(),
            "loop": self._loop.state_dict() if self._loop is not None else self._saved_loop,
            "components": {k: c.state_dict() for k, c in self._components().items()},
        }
        state.update(self._extra_state(include_buffer))
        return clone_state(state)

    def _extra_state(self, include_buffer: bool) -> dict[str, Any]:
        """Algorithm-specific additions to the checkpoint (counters, the replay buffer)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a checkpoint from :meth:`state_dict` (of the same algorithm and sizes)."""
        if state["algo"] != self.name:
            raise ValueError(f"checkpoint is for {state['algo']!r}, this agent is {self.name!r}")
        state = clone_state(state)
        self.num_steps, self.seed = int(state["num_steps"]), int(state["seed"])
        self.generator.set_state(state["rng"])
        for key, comp in self._components().items():
            comp.load_state_dict(state["components"][key])
        self._load_extra_state(state)
        self._loop, self._saved_loop = None, state["loop"]

    def _load_extra_state(self, state: dict[str, Any]) -> None:  # noqa: B027 (optional hook)
        """Inverse of :meth:`_extra_state`."""

    def load_weights(self, state: dict[str, Any]) -> list[str]:
        """Warm start: take the learned parts of a :meth:`state_dict` — every network (actor,
        critics, their targets, SAC's temperature) and every running normaliser — and leave
        the rest fresh: optimisers, exploration noise, buffers, step counter, RNG and env loop.

        The state must come from the same algorithm with the same network sizes (a mismatch
        is a ``ValueError`` naming the part). Returns the names of the parts loaded.
        """
        if state["algo"] != self.name:
            raise ValueError(f"checkpoint is for {state['algo']!r}, this agent is {self.name!r}")
        loaded = []
        for key, comp in self._components().items():
            if not isinstance(comp, nn.Module | RunningMeanStd) or key not in state["components"]:
                continue
            try:
                comp.load_state_dict(clone_state(state["components"][key]))
            except (RuntimeError, KeyError, ValueError) as err:
                first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                raise ValueError(f"{key}: cannot take the checkpoint's weights ({first})") from None
            loaded.append(key)
        return loaded

    # --- export -------------------------------------------------------------------------------
    @abstractmethod
    def _policy_parts(self) -> tuple[nn.Sequential, dict[str, Any]]:
        """The actor's pre-squash MLP and the policy metadata it needs: ``squash``, ``noise``
        and ``obs_norm`` (see :class:`~lab.algos.policy.Policy`)."""

    def policy(self, deterministic: bool = True) -> Policy:
        """A stand-alone copy of the current actor, for playback and evaluation.

        ``deterministic=False`` gives a policy that samples like training does (SAC, PPO: their
        Gaussian; DDPG, TD3: the exploration noise, taken as Gaussian with its std).
        """
        net, parts = self._policy_parts()
        metadata = {
            "algo": self.name,
            "obs_shape": list(self.observation_space.shape),
            "obs_low": np.asarray(self.observation_space.low, np.float64).tolist(),
            "obs_high": np.asarray(self.observation_space.high, np.float64).tolist(),
            "action_shape": list(self.action_space.shape),
            "action_low": np.asarray(self.action_space.low, np.float64).tolist(),
            "action_high": np.asarray(self.action_space.high, np.float64).tolist(),
            "num_steps": self.num_steps,
            **parts,
        }
        return Policy(float32_copy(net).cpu(), metadata, deterministic=deterministic)


def seeded_build(seed: int, build: Callable[[], Any]) -> Any:
    """Run ``build`` with torch's global RNG seeded, leaving the global RNG as it was."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()
