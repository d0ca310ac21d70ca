"""Checkpoint files: one `torch.save` dict per file, written atomically, loaded weights-only.

A checkpoint holds everything a resume needs (agent state, config, step, schedule, best
evaluation so far, torch's global RNG state), the exported deterministic policy, so playback
and `lab eval` never have to rebuild the agent, and (navigation env) the observation spec the
policy reads (``"observation"``: lab.sim ObservationSpec.to_dict()).

A planner file (lab.server.planners: a ``.toml`` with a ``[planner]`` table, e.g. the shipped
DWA) stands where a checkpoint would: `checkpoint_config`, `checkpoint_observation` and
`load_policy` answer for it; `load_checkpoint`, which returns network weights, refuses it.
"""

from __future__ import annotations

import io
import pickle
from itertools import pairwise
from pathlib import Path
from typing import Any

import torch

from lab.algos import Policy, load_policy_state, make_agent
from lab.server.config import ExperimentConfig, train_device
from lab.server.fsio import atomic_write_bytes
from lab.server.planners import is_planner_file, read_planner
from lab.sim import ObservationSpec

FORMAT = 1
_REQUIRED = ("format", "step", "config", "agent", "policy")


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write `state` (plus the format tag) to `path` atomically."""
    buf = io.BytesIO()
    torch.save({"format": FORMAT, **state}, buf)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint with `torch.load(weights_only=True)` (no arbitrary code on load)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    if is_planner_file(path):
        planner = read_planner(path)
        raise ValueError(
            f"{path}: the {planner.name.upper()} planner, not a trained network: it has no "
            "weights to export or train from (lab eval, lab render and the browser lab drive it)"
        )
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # any bytes at all: an unpickler fails in many ways (IndexError...)
        raise ValueError(_load_error(path, err)) from None
    if not isinstance(state, dict) or any(k not in state for k in _REQUIRED):
        raise ValueError(f"{path}: not a Mapless Lab checkpoint (missing keys)")
    if state["format"] != FORMAT:
        raise ValueError(
            f"{path}: checkpoint format {state['format']} (this version reads {FORMAT})"
        )
    return state


def _load_error(path: Path, err: Exception) -> str:
    """One line for a failed load. A file that needs more than the weights-only unpickler (a
    pickled object whose loading would call some function) is refused as such, naming what it
    asked for, instead of passing on torch's advice to retry with weights_only=False."""
    if not isinstance(err, pickle.UnpicklingError | RuntimeError | EOFError | ValueError):
        return f"{path}: not a readable checkpoint (not a torch checkpoint file)"
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    if not lines:
        return f"{path}: not a readable checkpoint ({type(err).__name__})"
    if lines[0].startswith("Weights only load failed"):
        blocked = next((line for line in lines if "GLOBAL" in line), None)
        if blocked is not None:
            return f"{path}: refused: not plain data, loading it could run code ({blocked})"
        after = [b for a, b in pairwise(lines) if a.endswith("WeightsUnpickler error:")]
        return f"{path}: not a readable checkpoint ({(after or lines)[0]})"
    return f"{path}: not a readable checkpoint ({lines[0]})"


def checkpoint_config(path: str | Path) -> ExperimentConfig:
    """The experiment config stored in a checkpoint (the env settings its policy expects;
    a checkpoint from before versioned observation specs gets ``env.obs_version = 1``; a
    planner file: the env it drives in)."""
    if is_planner_file(path):
        return read_planner(path).config
    return ExperimentConfig.from_dict(load_checkpoint(path)["config"], stored=True)


def checkpoint_observation(path: str | Path):
    """The lab.sim ObservationSpec a checkpoint's policy was trained with (recorded in it,
    or for an older checkpoint derived from its config as version 1); None for a Gymnasium
    env's checkpoint. A planner file: its config's spec."""
    if is_planner_file(path):
        return read_planner(path).config.observation_spec()
    state = load_checkpoint(path)
    if state.get("observation") is not None:
        return ObservationSpec.from_dict(state["observation"])
    return ExperimentConfig.from_dict(state["config"], stored=True).observation_spec()


def load_policy(
    path: str | Path, deterministic: bool = True, device: str | None = None, seed: int = 0
) -> Policy:
    """A checkpoint's exported policy (a lab.algos Policy; nothing of the agent is rebuilt):
    deterministic, or sampling the trained distribution (``lab.algos.sampling``: SAC/PPO their
    Gaussian, DDPG/TD3 their exploration noise as a Gaussian of its σ) from its own generator
    seeded ``seed``. On the CPU, or on ``device`` ("auto", "cpu", "cuda", "cuda:N"; a missing
    GPU is a ConfigError naming ``device``). A planner file gives its planner (deterministic,
    numpy: ``deterministic``, ``seed`` and ``device`` change nothing, though a device is still
    checked)."""
    target = train_device(device, key="device") if device is not None else None
    if is_planner_file(path):
        return read_planner(path).policy()
    policy = load_policy_state(load_checkpoint(path)["policy"], deterministic=deterministic)
    policy.seed(seed)
    return policy if target is None else policy.to(target)


def device_choices() -> tuple[str, ...]:
    """The device settings to offer someone choosing where a policy runs (the lab's Device
    dropdown): "cpu", "auto", "cuda" — offered without a GPU too, where choosing it says what
    torch sees (`load_policy`'s ConfigError) — and "cuda:N" for each further GPU torch sees."""
    gpus = torch.cuda.device_count() if torch.cuda.is_available() else 0
    return ("cpu", "auto", "cuda", *(f"cuda:{i}" for i in range(1, gpus)))


def build_agent(cfg: ExperimentConfig):
    """A fresh agent for ``cfg``'s algorithm, spaces (from an env of its settings: the
    navigation env or its Gymnasium env) and seed."""
    env = cfg.make_eval_env()
    try:
        return make_agent(
            cfg.algo.name,
            env.observation_space,
            env.action_space,
            num_envs=cfg.train.num_envs,
            seed=cfg.train.seed,
            **cfg.algo.hparams,
        )
    finally:
        env.close()
