"""NavSpec: the navigation env's settings in one frozen record, their defaults in one place."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from lab.sim import DEFAULT_SPEC, NavEnv, NavSpec, NavVecEnv


@pytest.mark.parametrize("env_class", [NavEnv, NavVecEnv])
def test_the_envs_defaults_are_the_specs(env_class) -> None:
    params = inspect.signature(env_class).parameters
    for field in dataclasses.fields(NavSpec):
        assert params[field.name].default == getattr(DEFAULT_SPEC, field.name), field.name


def test_an_env_keeps_the_spec_it_was_built_from() -> None:
    spec = DEFAULT_SPEC.replace(lidar_beams=12, goal_radius=0.4, dt=0.2, max_episode_steps=None)
    env = NavEnv(world="empty", **spec.kwargs())
    assert env.nav_spec == spec
    assert env.observation_space.shape == (12 + 5,)
    assert env.metadata["render_fps"] == pytest.approx(5.0)
    vec = NavVecEnv(2, worlds="empty", **spec.kwargs())
    assert vec.nav_spec == spec and vec.single_observation_space == env.observation_space


def test_the_spec_is_frozen_and_names_unknown_settings() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_SPEC.dt = 0.2  # type: ignore[misc]
    assert NavSpec.from_kwargs({"dt": 0.2}) == DEFAULT_SPEC.replace(dt=0.2)
    with pytest.raises(ValueError, match=r"^lidar_beam: unknown env setting"):
        NavSpec.from_kwargs({"lidar_beam": 12})
    assert DEFAULT_SPEC.range_limits == (0.12, 3.5)


def test_bad_settings_still_name_the_argument() -> None:
    with pytest.raises(ValueError, match="lidar_range: must be"):
        DEFAULT_SPEC.replace(lidar_range=(1.0,)).build_sim(1, shortest_path=False)
