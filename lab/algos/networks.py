"""Neural-network components: MLPs, actors and the batched critic ensemble.

Every network works in the *normalised* action space ``[-1, 1]^d``; the agents scale actions to
the environment's bounds (see :mod:`lab.algos.spaces`). Swap any of these for your own module
with the same call signature and pass it to the agent's constructor.

``seeds=S`` builds S independent copies of a network evaluated as one (one ``baddbmm`` per
layer, :class:`EnsembleLinear`): inputs and outputs then carry a leading seed dimension
(``obs [S, B, d] -> actions [S, B, a]``, ``Q [S, n, B]``). That is how
:class:`~lab.algos.seed_group.SeedGroup` and :class:`~lab.algos.ppo_seeds.PPOSeedGroup` train
S seeds of one experiment together.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

from lab.algos.precision import Bf16Layer
from lab.algos.sampling import LOG_STD_MAX, LOG_STD_MIN, gaussian, squash


class Linear(Bf16Layer, nn.Linear):
    """``nn.Linear`` that computes in bfloat16 inside bf16 updates (see
    :mod:`lab.algos.precision`) unless ``bf16=False`` (the output heads stay float32)."""

    def __init__(self, in_dim: int, out_dim: int, bf16: bool = True) -> None:
        super().__init__(in_dim, out_dim)
        self.bf16 = bf16

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.linear(*self.operands(x))


def mlp(
    in_dim: int,
    out_dim: int,
    hidden: Sequence[int],
    activation: type[nn.Module] = nn.ReLU,
    out_activation: type[nn.Module] | None = None,
    fp32_out: bool = True,
    seeds: int | None = None,
) -> nn.Sequential:
    """A plain multi-layer perceptron ``in -> hidden... -> out`` with PyTorch's default init.
    The output layer stays float32 in bf16 updates unless ``fp32_out=False``. ``seeds=S``:
    S independent MLPs in one, inputs ``[S, B, in]`` (:class:`EnsembleLinear` layers)."""

    def linear(a: int, b: int, bf16: bool = True) -> nn.Module:
        return Linear(a, b, bf16) if seeds is None else EnsembleLinear(seeds, a, b, fp32=not bf16)

    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for a, b in itertools.pairwise(dims):
        layers += [linear(a, b), _activation(activation)]
    layers.append(linear(dims[-1], out_dim, bf16=not fp32_out))
    if out_activation is not None:
        layers.append(_activation(out_activation))
    return nn.Sequential(*layers)


def _activation(kind: type[nn.Module]) -> nn.Module:
    """An activation layer; ReLU works in place (a linear layer's backward needs its input,
    not its output, so overwriting the output saves an allocation and a pass)."""
    return nn.ReLU(inplace=True) if kind is nn.ReLU else kind()


class DeterministicActor(nn.Module):
    """μ(s) ∈ [-1, 1]^d: an MLP with a tanh output (DDPG, TD3); ``seeds``: see the module."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (256, 256),
        seeds: int | None = None,
    ) -> None:
        super().__init__()
        self.net = mlp(obs_dim, act_dim, hidden, out_activation=nn.Tanh, seeds=seeds)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def policy_head(self) -> tuple[nn.Sequential, str]:
        """(pre-squash MLP, squash) for :class:`~lab.algos.policy.Policy`: μ(s) = tanh(net(s))."""
        return nn.Sequential(*self.net[:-1]), "tanh"


class SquashedGaussianActor(nn.Module):
    """π(a|s) = tanh(N(μ(s), σ(s))) (SAC). ``forward`` gives the deterministic action tanh(μ);
    ``seeds``: see the module."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (256, 256),
        seeds: int | None = None,
    ) -> None:
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[-1], hidden[:-1], out_activation=nn.ReLU,
                         fp32_out=False, seeds=seeds)  # fmt: skip
        self.head = (
            Linear(hidden[-1], 2 * act_dim, bf16=False)
            if seeds is None
            else EnsembleLinear(seeds, hidden[-1], 2 * act_dim, fp32=True)
        )

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log standard deviation of the pre-tanh Gaussian."""
        mean, log_std = self.head(self.trunk(obs)).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample a = tanh(μ + σ ε) and its log-probability log π(a|s).

        The tanh change of variables subtracts Σ log(1 − tanh²(u)), computed in the stable form
        2 (log 2 − u − softplus(−2u)) (Haarnoja et al. 2018, appendix C).
        """
        mean, log_std = self.distribution(obs)
        u, eps = gaussian(mean, log_std.exp(), generator)  # lab.algos.sampling: the one draw
        log_prob = (-0.5 * eps.square() - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (2 * (math.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1)
        return squash(u, "tanh"), log_prob

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.distribution(obs)[0])

    def policy_head(self) -> tuple[nn.Sequential, str]:
        """(MLP giving [mean, log σ], squash) for :class:`~lab.algos.policy.Policy`."""
        return nn.Sequential(*self.trunk, self.head), "tanh"


class EnsembleLinear(Bf16Layer, nn.Module):
    """``n`` independent linear layers evaluated as one batched matmul (``torch.baddbmm``).

    Weight ``[n, in, out]``; input ``[n, B, in]`` (or ``[B, in]``, shared by all members).
    Each member is initialised on its own exactly like ``nn.Linear`` (U(±1/√in)), so the
    members start different and, having separate parameters, stay independent.
    ``members=k`` evaluates only the first k. ``fp32=True`` keeps it float32 in bf16 updates.
    ``seeds=S`` holds S groups of ``n`` (weight ``[S·n, in, out]``, seed-major); ``members=k``
    then evaluates the first k of every seed's group (input and output ``[S·k, B, ·]``).
    """

    def __init__(
        self, n: int, in_dim: int, out_dim: int, fp32: bool = False, seeds: int | None = None
    ) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_dim)
        total = n * (seeds or 1)
        self.weight = nn.Parameter(torch.empty(total, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(total, 1, out_dim).uniform_(-bound, bound))
        self.bf16 = not fp32
        self.n, self.seeds = n, seeds

    def forward(self, x: torch.Tensor, members: int | None = None) -> torch.Tensor:
        x, weight, bias = self.operands(x)
        if members is not None and self.seeds is None:
            weight, bias = weight[:members], bias[:members]
        elif members is not None and members < self.n:  # the first k of each seed: a view
            groups = (self.seeds, self.n)
            weight = weight.unflatten(0, groups)[:, :members].flatten(0, 1)
            bias = bias.unflatten(0, groups)[:, :members].flatten(0, 1)
        if x.dim() == 2:
            x = x.expand(weight.shape[0], *x.shape)
        return torch.baddbmm(bias, x, weight)


class CriticEnsemble(nn.Module):
    """``n`` independent Q-networks Q_i(s, a) evaluated together: ``forward -> [n, B]``.

    TD3 and SAC use n = 2 (clipped double Q); DDPG uses n = 1. One batched matmul per layer
    evaluates all members, which is what makes the twin critics cheap on a CPU. ``seeds=S``:
    S such ensembles, S·n members in each layer (``obs [S, B, d] -> Q [S, n, B]``).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (256, 256),
        n: int = 2,
        seeds: int | None = None,
    ) -> None:
        super().__init__()
        dims = [obs_dim + act_dim, *hidden, 1]
        pairs = list(itertools.pairwise(dims))
        self.layers = nn.ModuleList(
            EnsembleLinear(n, a, b, fp32=i == len(pairs) - 1, seeds=seeds)
            for i, (a, b) in enumerate(pairs)
        )
        self.n, self.seeds = n, seeds

    def forward(
        self, obs: torch.Tensor, act: torch.Tensor, members: int | None = None
    ) -> torch.Tensor:
        """Q-values ``[members or n, B]`` (``[S, members or n, B]`` with seeds); ``members=1``
        evaluates Q_1 alone (TD3's actor loss)."""
        x = torch.cat([obs, act], dim=-1)
        if self.seeds is not None:  # [S, B, in] -> [S·m, B, in]: each seed's input, per member
            m = members or self.n
            x = x.unsqueeze(1).expand(-1, m, -1, -1).flatten(0, 1)
        for layer in self.layers[:-1]:
            x = layer(x, members).relu_()  # in place: baddbmm's backward does not need its output
        q = self.layers[-1](x, members).squeeze(-1)
        return q if self.seeds is None else q.unflatten(0, (self.seeds, -1))


class GaussianActorCritic(nn.Module):
    """PPO's policy and value networks: π(a|s) = N(μ(s), exp(log σ)), V(s).

    Separate tanh MLPs with orthogonal initialisation and a state-independent log σ — the
    setup of Schulman et al. 2017 (PPO, MuJoCo) and OpenAI Baselines' ``ppo2``. ``seeds=S``
    (see the module; :class:`~lab.algos.ppo_seeds.PPOSeedGroup`): obs ``[S, B, d] -> mean
    [S, B, a], V [S, B]``, log σ stored flat ``[S·a]``, seed-major (seed k's block is its
    log σ, as :func:`~lab.algos.seeds.seed_views` maps blocks). Its initial weights are
    placeholders (`EnsembleLinear`'s): the group copies its seeds' own networks in.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (64, 64),
        log_std_init: float = 0.0,
        seeds: int | None = None,
    ) -> None:
        super().__init__()
        self.pi = mlp(obs_dim, act_dim, hidden, activation=nn.Tanh, seeds=seeds)
        self.v = mlp(obs_dim, 1, hidden, activation=nn.Tanh, seeds=seeds)
        self.log_std = nn.Parameter(torch.full(((seeds or 1) * act_dim,), float(log_std_init)))
        self.seeds = seeds
        for net, last_gain in ((self.pi, 0.01), (self.v, 1.0)):
            linears = [m for m in net if isinstance(m, nn.Linear)]
            for i, layer in enumerate(linears):
                gain = last_gain if i == len(linears) - 1 else math.sqrt(2)
                nn.init.orthogonal_(layer.weight, gain)
                nn.init.zeros_(layer.bias)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.v(obs).squeeze(-1)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log standard deviation of the Gaussian policy (broadcast to the batch)."""
        mean = self.pi(obs)
        log_std = self.log_std if self.seeds is None else self.log_std.view(self.seeds, 1, -1)
        return mean, log_std.expand_as(mean)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.pi(obs).clamp(-1.0, 1.0)

    def policy_head(self) -> tuple[nn.Sequential, str]:
        """(mean MLP, squash) for :class:`~lab.algos.policy.Policy`: actions clip(μ(s), ±1)."""
        return nn.Sequential(*self.pi), "clip"
