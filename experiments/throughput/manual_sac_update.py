"""Would a SAC update without autograd reach the 3x throughput target? A measurement.

``python -m experiments.throughput.manual_sac_update > experiments/throughput/manual.json``

Writes one SAC update (Haarnoja et al. 2018) for lab's default networks — a 256x256
``SquashedGaussianActor`` and the twin ``CriticEnsemble`` — with every gradient derived by hand
(ReLU masks, the tanh-squash and log-probability terms, clipped double-Q routed to the smaller
critic), so the update issues ~200 aten ops instead of autograd's ~840. It runs on the agent's
own parameters, bf16 working copies and optimisers, checks that it lands on the same weights as
``SAC._update`` (same batch, same noise), and times both interleaved in one process (process CPU
time, best of 9 x 20 updates). An experiment, not part of the library: it answers whether op
overhead is what stands between lab.algos and 3x Stable-Baselines3.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable

import gymnasium as gym
import torch

from lab.algos.base import soft_update
from lab.algos.buffers import Batch
from lab.algos.sac import SAC
from lab.algos.sampling import LOG_STD_MAX, LOG_STD_MIN, gaussian

HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
relu_backward = torch.ops.aten.threshold_backward


def _operands(layer: torch.nn.Module, bf16: bool) -> list[torch.Tensor]:
    """The (weight, bias) the layer computes with: its bf16 working copies or its parameters."""
    if bf16 and layer.working is not None:
        return [t.detach() for t in layer.working.operands(layer.weight, layer.bias)]
    return [layer.weight, layer.bias]


def _set_grads(layer: torch.nn.Module, weight_grad: torch.Tensor, bias_grad: torch.Tensor) -> None:
    """The float32 parameters' gradients (where bf16 ones were computed, cast as autograd does)."""
    layer.weight.grad, layer.bias.grad = weight_grad.float(), bias_grad.float()


def _trunk(agent: SAC) -> list[torch.nn.Module]:
    return [m for m in agent.actor.trunk if isinstance(m, torch.nn.Linear)]


def _actor_forward(agent: SAC, obs: torch.Tensor, dtype: torch.dtype, bf16: bool):
    """a ~ tanh(N(mu, sigma)), log pi(a|s), and what the backward pass needs."""
    trunk = [_operands(m, bf16) for m in _trunk(agent)]
    x = obs.to(dtype)
    acts = [x]
    for w, b in trunk:
        x = torch.addmm(b, x, w.t()).relu_()
        acts.append(x)
    h = x.float()
    mean, log_std_raw = torch.addmm(agent.actor.head.bias, h, agent.actor.head.weight.t()).chunk(
        2, -1
    )
    log_std = log_std_raw.clamp(LOG_STD_MIN, LOG_STD_MAX)
    std = log_std.exp()
    u, eps = gaussian(mean, std, agent.generator)  # the actor's own draw (lab.algos.sampling)
    a = torch.tanh(u)
    log_prob = (-0.5 * eps.square() - log_std - HALF_LOG_2PI).sum(-1)
    log_prob -= (2 * (math.log(2) - u - torch.nn.functional.softplus(-2 * u))).sum(-1)
    return a, log_prob, (trunk, acts, h, log_std_raw, std, eps)


def _critic_forward(layers, obs: torch.Tensor, act: torch.Tensor, dtype: torch.dtype):
    x = torch.cat([obs, act], -1).to(dtype)
    x = x.expand(layers[0][0].shape[0], *x.shape)
    acts = [x]
    for w, b in layers[:-1]:
        x = torch.baddbmm(b, x, w).relu_()
        acts.append(x)
    h = x.float()
    return torch.baddbmm(layers[-1][1], h, layers[-1][0]).squeeze(-1), acts, h


@torch.no_grad()
def manual_update(agent: SAC, batch: Batch, bf16: bool) -> None:
    """One SAC update, gradients by hand; the same maths as ``SAC._update``."""
    dtype = torch.bfloat16 if bf16 else torch.float32
    cfg, n = agent.cfg, batch.obs.shape[0]
    critic = [_operands(m, bf16) for m in agent.critic.layers]
    target = [_operands(m, bf16) for m in agent.critic_target.layers]
    alpha = agent.temperature.log_alpha.exp()

    next_a, next_log_prob, _ = _actor_forward(agent, batch.next_obs, dtype, bf16)
    next_q = _critic_forward(target, batch.next_obs, next_a, dtype)[0].min(0).values
    y = batch.rewards + batch.discount * (1 - batch.terminated) * (next_q - alpha * next_log_prob)

    q, acts, h = _critic_forward(critic, batch.obs, batch.actions, dtype)
    dq = ((q - y) * (2.0 / n)).unsqueeze(-1)  # d/dq of sum_i mean_B (q_i - y)^2
    w_out = critic[-1][0]
    _set_grads(agent.critic.layers[-1], h.transpose(1, 2) @ dq, dq.sum(1, keepdim=True))
    g = relu_backward((dq * w_out.transpose(1, 2)).to(dtype), acts[-1], 0)
    for i in range(len(critic) - 2, -1, -1):
        w = critic[i][0]
        _set_grads(agent.critic.layers[i], acts[i].transpose(1, 2) @ g, g.sum(1, keepdim=True))
        if i > 0:
            g = relu_backward(g @ w.transpose(1, 2), acts[i], 0)
    agent.critic_optim.step()
    critic = [_operands(m, bf16) for m in agent.critic.layers]  # the stepped critic

    a, log_prob, (trunk, a_acts, a_h, log_std_raw, std, eps) = _actor_forward(
        agent, batch.obs, dtype, bf16
    )
    q_pi, c_acts, _ = _critic_forward(critic, batch.obs, a, dtype)
    dq = torch.zeros_like(q_pi).scatter_(0, q_pi.argmin(0, keepdim=True), -1.0 / n)
    g = relu_backward((dq.unsqueeze(-1) * w_out.transpose(1, 2)).to(dtype), c_acts[-1], 0)
    for i in range(len(critic) - 2, 0, -1):
        g = relu_backward(g @ critic[i][0].transpose(1, 2), c_acts[i], 0)
    obs_dim = batch.obs.shape[1]
    da = (g @ critic[0][0][:, obs_dim:, :].transpose(1, 2)).sum(0).float()
    s = alpha / n  # d/du of alpha * log pi: tanh's log-Jacobian gives +2 tanh(u) per dimension
    du = da * (1 - a.square()) + 2 * s * a
    dlog_std = (du * std * eps - s) * ((log_std_raw >= LOG_STD_MIN) & (log_std_raw <= LOG_STD_MAX))
    d_out = torch.cat([du, dlog_std], -1)
    head = agent.actor.head
    head.weight.grad, head.bias.grad = d_out.t() @ a_h, d_out.sum(0)
    g = relu_backward((d_out @ head.weight).to(dtype), a_acts[-1], 0)
    for i in range(len(trunk) - 1, -1, -1):
        w = trunk[i][0]
        _set_grads(_trunk(agent)[i], g.t() @ a_acts[i], g.sum(0))
        if i > 0:
            g = relu_backward(g @ w, a_acts[i], 0)
    agent.actor_optim.step()

    agent.temperature.log_alpha.grad = -(log_prob + agent.target_entropy).mean()
    agent.alpha_optim.step()
    soft_update(agent.critic_target, agent.critic, cfg.tau)


def _agent(bf16: bool, discount: float | None = None) -> SAC:
    """A SAC agent with 4096 random transitions stored, each discounted ``discount`` (None: γ;
    γ^m for m-step returns)."""
    env = gym.make("Pendulum-v1")
    agent = SAC(env.observation_space, env.action_space, seed=0, bf16=bf16, learning_starts=0)
    g = torch.Generator().manual_seed(1)
    k = 4096
    agent.buffer.add(
        torch.randn(k, 3, generator=g), torch.rand(k, 1, generator=g) * 2 - 1,
        torch.randn(k, generator=g), torch.randn(k, 3, generator=g),
        (torch.rand(k, generator=g) < 0.1).float(),
        None if discount is None else torch.full((k,), discount),
    )  # fmt: skip
    return agent


def weight_diff(bf16: bool, discount: float | None = None, updates: int = 3):
    """Two agents, one updated by ``SAC._update`` and one by hand, on the same batches and
    noise: (their largest weight difference after ``updates`` updates, the agents)."""
    auto, manual = _agent(bf16, discount), _agent(bf16, discount)
    for _ in range(updates):
        with auto.precision.compute():
            auto._update(auto.buffer.sample(256, auto.generator))
        manual_update(manual, manual.buffer.sample(256, manual.generator), bf16)
    diff = max(
        float((p - q).detach().abs().max())
        for net in ("actor", "critic")
        for p, q in zip(
            getattr(auto, net).parameters(), getattr(manual, net).parameters(), strict=True
        )
    )
    return diff, auto, manual


def _best_ms(step: Callable[[], None], rounds: int = 9, per_round: int = 20) -> list[float]:
    times = []
    for _ in range(rounds):
        t0 = time.process_time()
        for _ in range(per_round):
            step()
        times.append((time.process_time() - t0) / per_round * 1e3)
    return times


def measure(bf16: bool) -> dict[str, float | str]:
    diff, auto, manual = weight_diff(bf16)  # the two must land on the same weights

    def auto_step() -> None:
        with auto.precision.compute():
            auto._update(auto.buffer.sample(256, auto.generator))

    def manual_step() -> None:
        manual_update(manual, manual.buffer.sample(256, manual.generator), bf16)

    autograd_ms, manual_ms = [], []
    for _ in range(9):  # interleaved rounds, so load changes hit both alike
        autograd_ms += _best_ms(auto_step, rounds=1)
        manual_ms += _best_ms(manual_step, rounds=1)
    return {
        "precision": "bf16" if bf16 else "fp32",
        "autograd_ms": round(min(autograd_ms), 3),
        "manual_ms": round(min(manual_ms), 3),
        "max_weight_diff_after_3_updates": diff,
    }


if __name__ == "__main__":
    torch.set_num_threads(1)
    print(json.dumps([measure(False), measure(True)], indent=2))
