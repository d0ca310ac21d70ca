"""The shipped policies still drive: each one, loaded the way the lab loads it, reaches its goals.

Every `experiments/policies/*.pt` is loaded with `load_policy` (torch.load weights_only=True)
and evaluated deterministically with the env settings stored in it (`checkpoint_config`) on a
small seeded set of start/goal pairs. The thresholds sit a little below each row's target
(experiments/README.md, "Navigation policies"), so a regression in the simulator, the
observation layout, the reward/outcome logic or the policy loader fails here.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lab.server import (
    checkpoint_config,
    checkpoint_observation,
    evaluate,
    load_checkpoint,
    load_policy,
)

POLICIES = Path(__file__).resolve().parents[2] / "experiments" / "policies"
HELDOUT = Path(__file__).resolve().parents[2] / "experiments" / "nav" / "eval_worlds"
EPISODES = 20
SEED = 31_337  # neither the training eval set (10 000) nor the README table's set (20 260)

# file -> (evaluation worlds, or None for the world it was trained in; minimum success rate)
SHIPPED: dict[str, tuple[str | None, float]] = {
    "default.pt": (None, 0.85),
    "cluttered.pt": (None, 0.85),
    "empty.pt": (None, 0.9),
    "escape.pt": (None, 0.8),
    "random.pt": (str(HELDOUT / "random_heldout"), 0.8),
    "moving.pt": (None, 0.75),
}
MAX_BYTES = 1_000_000


def _shipped() -> list[str]:
    return sorted(p.name for p in POLICIES.glob("*.pt"))


def test_default_policy_is_shipped() -> None:
    assert (POLICIES / "default.pt").is_file(), "the browser lab's default policy is missing"
    cfg = checkpoint_config(POLICIES / "default.pt")
    assert cfg.make_world().name == "cluttered"
    assert (cfg.robot.preset, cfg.lidar.beams) == ("burger", 36)


@pytest.mark.parametrize("name", _shipped())
def test_shipped_policy_reaches_goals(name: str) -> None:
    assert name in SHIPPED, f"{name}: add its evaluation worlds and threshold to SHIPPED"
    path = POLICIES / name
    assert path.stat().st_size < MAX_BYTES, f"{name}: shipped policies must stay small"
    load_checkpoint(path)  # weights-only load of the whole file
    worlds, threshold = SHIPPED[name]
    cfg = checkpoint_config(path)
    result = evaluate(load_policy(path), worlds, episodes=EPISODES, seed=SEED, config=cfg)
    assert result.success_rate >= threshold, (name, result.to_dict())
    assert result.success_rate + result.collision_rate + result.timeout_rate == pytest.approx(1)


@pytest.mark.parametrize("name", _shipped())
def test_shipped_policy_is_fed_the_spec_it_was_trained_with(name: str) -> None:
    """Policies trained before versioned observation specs read the goal distance over the
    training arena's diagonal (version 1); the env their config builds does exactly that."""
    path = POLICIES / name
    spec, cfg = checkpoint_observation(path), checkpoint_config(path)
    env = cfg.make_eval_env()
    assert env.observation_spec == spec
    obs, info = env.reset(seed=0)
    arena = env.world.arena
    scale = spec.goal_range if spec.version >= 2 else math.hypot(arena.width, arena.height)
    assert obs[spec.beams] == pytest.approx(min(info["distance_to_goal"] / scale, 1.0), rel=1e-6)
