"""The shipped policies still drive, and their catalogue tells the truth about each file.

Every shipped policy (package data: lab/policies/, `lab.server.shipped_policies`) is loaded
with `load_policy` (torch.load weights_only=True) and evaluated deterministically with the env
settings stored in it (`checkpoint_config`) on a small seeded set of start/goal pairs. The
thresholds sit a little below each row's target (experiments/README.md, "Navigation
policies"), so a regression in the simulator, the observation layout, the reward/outcome logic
or the policy loader fails here. Each catalogue entry (world, algorithm, robot, steps,
observation spec, SHA-256) must be what experiments/nav/ship.py would write for its file, so a
file replaced without re-shipping it fails too.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path

import pytest

from lab.server import (
    checkpoint_config,
    checkpoint_observation,
    eval_set,
    evaluate,
    is_planner_file,
    load_checkpoint,
    load_policy,
    read_planner,
    shipped_policies,
    shipped_policy,
    trained_world,
)
from lab.server.policies import CATALOGUE, observation_spec, shipped_dir

REPO = Path(__file__).resolve().parents[2]
HELDOUT = REPO / "experiments" / "nav" / "eval_worlds"
EPISODES = 20
SEED = 31_337  # neither the training eval set (10 000) nor the README table's set (20 260)

# name -> (evaluation worlds, or None for the world it was trained in; minimum success rate)
SHIPPED: dict[str, tuple[str | None, float]] = {
    "generalist": (None, 0.9),  # its training family: a fresh `mixed_presets` layout each episode
    "cluttered": (None, 0.85),
    "empty": (None, 0.9),
    "escape": (None, 0.8),
    "random": (str(HELDOUT / "random_heldout"), 0.8),
    "moving": (None, 0.75),
    "DWA": (str(HELDOUT / "random_heldout"), 0.85),  # the planner: 100% of its 200 held out
}
MAX_BYTES = 2_500_000  # the 256×256 generalist with its critics and their targets: 1.9 MB
FAMILY_EPISODES = 40
# set -> minimum success of the shipped generalist on FAMILY_EPISODES other episodes of it: a few
# points below the shipped seed's row in experiments/generalist/results/ (200 episodes each)
GENERALIST_FAMILIES = {
    "random": 0.95,  # row: 100 % (every set at 100 % gets 0.95: two failures in 40)
    "empty": 0.95,
    "cluttered": 0.95,
    "escape": 0.92,  # row: 98.5 % (this sample: 100 %)
    "moving": 0.8,  # row: 91.5 % (this sample: 87.5 %)
    "rooms": 0.75,  # row: 81.5 % (this sample: 85 %)
    "large": 0.95,
    "lidar_noise": 0.95,
    "speed_error": 0.95,
}


def _names() -> list[str]:
    return [p.name for p in shipped_policies()]


def test_the_package_holds_each_catalogued_file_once_and_nothing_else() -> None:
    folder = shipped_dir()
    assert folder == REPO / "lab" / "policies"  # found through importlib.resources
    files = sorted(p.name for p in folder.iterdir() if p.suffix in (".pt", ".toml"))
    assert files == sorted(p.path.name for p in shipped_policies())
    assert not (REPO / "experiments" / "policies").exists(), "one copy of each policy: lab's"
    assert (folder / CATALOGUE).is_file()
    assert all(re.fullmatch(r"[A-Za-z0-9_-]+", p.name) for p in shipped_policies())  # no path


def test_default_policy_is_the_generalist() -> None:
    default = shipped_policy("default")
    assert default.name == "generalist" and default.aliases == ("default",)
    assert shipped_policies()[0] == default  # listed first
    cfg = checkpoint_config(default.path)
    assert cfg.make_world().generator == "mixed_presets" and cfg.make_world().procedural
    assert (cfg.robot.preset, cfg.lidar.beams, cfg.env.obs_version) == ("burger", 36, 2)
    # trained with per-episode LiDAR noise and speed error, shipped with its env nominal
    assert (cfg.lidar.noise_std, cfg.robot.speed_error, cfg.env.randomize_perturbations) == (
        0.0,
        0.0,
        False,
    )


@pytest.mark.parametrize("set_name", list(GENERALIST_FAMILIES))
def test_the_generalist_drives_every_held_out_family(set_name: str) -> None:
    """Its table row's set (lab.server.eval_sets), a sample of other episodes of it."""
    path = shipped_policy("generalist").path
    chosen = eval_set(set_name)
    cfg = chosen.configure(checkpoint_config(path))
    result = evaluate(load_policy(path), chosen.worlds(), episodes=FAMILY_EPISODES, seed=SEED,
                      config=cfg)  # fmt: skip
    assert result.success_rate >= GENERALIST_FAMILIES[set_name], result.to_dict()


@pytest.mark.parametrize("name", _names())
def test_the_catalogue_entry_describes_its_file(name: str) -> None:
    p = shipped_policy(name)
    assert p.path.stat().st_size < MAX_BYTES, f"{name}: shipped policies must stay small"
    assert hashlib.sha256(p.path.read_bytes()).hexdigest() == p.sha256, (
        f"{name}: the file changed; re-ship it (python -m experiments.nav.ship --refresh {name})"
    )
    cfg = checkpoint_config(p.path)
    if is_planner_file(p.path):  # a classical planner: no weights, no training steps
        algo, steps, size = read_planner(p.path).name, 0, load_policy(p.path).spec.size
    else:
        state = load_checkpoint(p.path)  # weights-only load of the whole file
        algo, steps = cfg.algo.name, state["step"]
        size = load_policy(p.path).metadata["obs_shape"][0]
    assert (p.world, p.algo, p.robot, p.steps) == (
        trained_world(cfg),
        algo,
        cfg.robot.preset,
        steps,
    )
    assert p.observation == observation_spec(cfg)
    assert p.observation["size"] == size
    rates = [p.heldout[k] for k in ("success_rate", "collision_rate", "timeout_rate")]
    assert sum(rates) == pytest.approx(1) and p.heldout["episodes"] == 200


@pytest.mark.parametrize("name", _names())
def test_shipped_policy_reaches_goals(name: str) -> None:
    assert name in SHIPPED, f"{name}: add its evaluation worlds and threshold to SHIPPED"
    path = shipped_policy(name).path
    worlds, threshold = SHIPPED[name]
    cfg = checkpoint_config(path)
    result = evaluate(load_policy(path), worlds, episodes=EPISODES, seed=SEED, config=cfg)
    assert result.success_rate >= threshold, (name, result.to_dict())
    assert result.success_rate + result.collision_rate + result.timeout_rate == pytest.approx(1)


@pytest.mark.parametrize("name", _names())
def test_shipped_policy_is_fed_the_spec_it_was_trained_with(name: str) -> None:
    """Policies trained before versioned observation specs read the goal distance over the
    training arena's diagonal (version 1); the env their config builds does exactly that."""
    path = shipped_policy(name).path
    spec, cfg = checkpoint_observation(path), checkpoint_config(path)
    env = cfg.make_eval_env()
    assert env.observation_spec == spec
    obs, info = env.reset(seed=0)
    arena = env.world.arena
    scale = spec.goal_range if spec.version >= 2 else math.hypot(arena.width, arena.height)
    assert obs[spec.beams] == pytest.approx(min(info["distance_to_goal"] / scale, 1.0), rel=1e-6)
