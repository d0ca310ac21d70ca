"""ExperimentConfig produces the lab.sim NavSpec; its tables' defaults are the spec's."""

from __future__ import annotations

from lab.server import ExperimentConfig
from lab.sim import DEFAULT_SPEC, NavEnv, RewardSpec


def test_a_default_config_is_the_default_spec() -> None:
    spec = ExperimentConfig().nav_spec()
    assert spec.replace(reward=DEFAULT_SPEC.reward) == DEFAULT_SPEC
    assert RewardSpec.from_config(spec.reward) == RewardSpec.from_config(DEFAULT_SPEC.reward)


def test_the_config_spec_builds_the_env(tiny_dict) -> None:
    tiny_dict["lidar"] = {"beams": 24, "range_max": 3.0}
    tiny_dict["env"] = {"goal_radius": 0.25, "previous_action": False}
    cfg = ExperimentConfig.from_dict(tiny_dict)
    spec = cfg.nav_spec()
    assert (spec.lidar_beams, spec.range_limits, spec.goal_radius) == (24, (0.12, 3.0), 0.25)
    assert cfg.env_kwargs() == spec.kwargs()
    assert cfg.make_eval_env().nav_spec == spec
    assert NavEnv(world="empty", **cfg.env_kwargs()).nav_spec == spec
