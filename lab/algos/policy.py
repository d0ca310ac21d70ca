"""The inference-only policy a trained agent exports for playback, evaluation and ONNX.

A :class:`Policy` is an ``nn.Module`` holding a plain MLP (``Linear`` / ``ReLU`` / ``Tanh``
layers), optional observation normalisation, a squashing function into [-1, 1] and the map to
the env's action bounds. It needs nothing from the agent that made it, and ``export_state`` /
:func:`load_policy_state` round-trip it through ``torch.load(weights_only=True)``.

``metadata`` describes it: algorithm, observation/action shapes and bounds, ``obs_norm``
(``{"mean", "var", "clip"}`` or None), ``squash`` ("tanh" or "clip") and ``noise`` — how a
*stochastic* policy samples (``{"kind": "state" | "pre" | "post", "std": ...}``), which
:mod:`lab.algos.sampling` defines and implements for the agents and this class alike.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from lab.algos.sampling import SQUASHES, check_noise, sample_action, squash

_ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh}
# A deterministic policy's batches are padded to at least this many rows: torch's CPU GEMM
# takes other kernels for 1-3 rows, which sum in another order, so an observation's action
# differed in the last bits between a batch of one (lab render, the stress map's last
# episodes) and of 32 (lab eval), and a chaotic episode (a robot grazing a wall end) could end
# differently. From 4 rows on every batch size gives each row the same bits (tested).
MIN_ROWS = 4


class Policy(nn.Module):
    """obs → action in env bounds. Deterministic unless built with ``deterministic=False``;
    a stochastic policy draws from its own ``generator`` (reseed with ``seed(n)``)."""

    def __init__(
        self, net: nn.Sequential, metadata: dict[str, Any], deterministic: bool = True
    ) -> None:
        super().__init__()
        for layer in net:
            if not isinstance(layer, nn.Linear) and _name(layer) not in _ACTIVATIONS:
                raise ValueError(f"Policy: unsupported layer {layer!r}")
        if metadata["squash"] not in SQUASHES:
            raise ValueError(f"Policy: unknown squash {metadata['squash']!r}")
        self.act_dim = int(np.prod(metadata["action_shape"]))
        try:
            check_noise(metadata["noise"], self.act_dim)
        except ValueError as err:
            raise ValueError(f"Policy: {err}") from None
        self.net = net
        self.metadata = metadata
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(0)
        low = torch.as_tensor(metadata["action_low"], dtype=torch.float32)
        high = torch.as_tensor(metadata["action_high"], dtype=torch.float32)
        self.register_buffer("center", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)
        norm = metadata.get("obs_norm")
        self.normalize = norm is not None
        mean = torch.as_tensor(norm["mean"] if norm else [0.0], dtype=torch.float32)
        std = torch.as_tensor(np.sqrt(np.asarray(norm["var"]) + 1e-8) if norm else [1.0])
        self.register_buffer("obs_mean", mean)
        self.register_buffer("obs_std", std.float())
        self.obs_clip = float(norm["clip"]) if norm else 0.0
        self.requires_grad_(False)
        self.eval()

    def seed(self, seed: int) -> None:
        """Restart the sampling RNG of a stochastic policy."""
        self.generator.manual_seed(seed)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.normalize:
            obs = ((obs - self.obs_mean) / self.obs_std).clamp(-self.obs_clip, self.obs_clip)
        out, meta = self.net(obs), self.metadata
        if self.deterministic:
            action = squash(out[..., : self.act_dim], meta["squash"])
        else:
            action = sample_action(out, meta["noise"], meta["squash"], self.act_dim, self.generator)
        return self.center + self.half_range * action

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (float32) for a batch ``[B, d]`` or a single observation ``[d]``, computed
        on the policy's device (``policy.to("cuda")``; the CPU by default). Deterministic
        actions do not depend on the batch an observation comes in (`MIN_ROWS`)."""
        with torch.no_grad():
            obs_t = torch.as_tensor(obs, dtype=torch.float32).to(self.center.device)
            n = obs_t.shape[0] if obs_t.ndim == 2 else 1
            if not self.deterministic or obs_t.ndim not in (1, 2) or not 0 < n < MIN_ROWS:
                return self(obs_t).cpu().numpy()
            rows = obs_t.reshape(n, -1)
            padded = torch.cat([rows, rows[-1:].expand(MIN_ROWS - n, -1)])
            return self(padded)[:n].reshape(*obs_t.shape[:-1], -1).cpu().numpy()

    def export_state(self) -> dict[str, Any]:
        """Layers and metadata as tensors and plain Python values only."""
        layers: list[dict[str, Any]] = []
        for layer in self.net:
            if isinstance(layer, nn.Linear):
                layers.append(
                    {
                        "kind": "linear",
                        "weight": layer.weight.detach().cpu().clone(),
                        "bias": layer.bias.detach().cpu().clone(),
                    }
                )
            else:
                layers.append({"kind": _name(layer)})
        return {"layers": layers, "metadata": self.metadata}


def _name(layer: nn.Module) -> str:
    return type(layer).__name__.lower()


def load_policy_state(state: dict[str, Any], deterministic: bool = True) -> Policy:
    """Rebuild a :class:`Policy` from :meth:`Policy.export_state`'s output."""
    layers: list[nn.Module] = []
    for spec in state["layers"]:
        if spec["kind"] == "linear":
            out_dim, in_dim = spec["weight"].shape
            linear = nn.Linear(in_dim, out_dim)
            with torch.no_grad():
                linear.weight.copy_(spec["weight"])
                linear.bias.copy_(spec["bias"])
            layers.append(linear)
        elif spec["kind"] in _ACTIVATIONS:
            layers.append(_ACTIVATIONS[spec["kind"]]())
        else:
            raise ValueError(f"policy state: unknown layer kind {spec['kind']!r}")
    return Policy(nn.Sequential(*layers), state["metadata"], deterministic=deterministic)
