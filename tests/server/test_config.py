"""Config validation: every bad value names its dotted key; round trips keep the config."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lab.server import ConfigError, ExperimentConfig, load_config

EXAMPLES = sorted((Path(__file__).parents[2] / "experiments" / "nav").glob("*.toml"))


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"train": {"num_envs": 0}}, "train.num_envs: must be greater than or equal to 1, got 0"),
        ({"train": {"threads": 65}}, "train.threads: must be less than or equal to 64, got 65"),
        ({"train": {"total_steps": "x"}}, "train.total_steps: must be an integer, got 'x'"),
        # Strict types: lax pydantic would read these strings as 100 / False / 5.0.
        ({"train": {"total_steps": "100"}}, "train.total_steps: must be an integer, got '100'"),
        ({"train": {"total_steps": True}}, "train.total_steps: must be an integer, got True"),
        ({"lidar": {"beams": "36"}}, "lidar.beams: must be an integer, got '36'"),
        ({"env": {"dt": "0.1"}}, "env.dt: must be a number, got '0.1'"),
        ({"robot": {"allow_reverse": "no"}}, "robot.allow_reverse: must be a valid boolean"),
        ({"train": {"save_replay_buffer": 1}}, "train.save_replay_buffer: must be a valid boolean"),
        ({"reward": {"weights": {"goal": "5"}}}, "reward.weights.goal: must be a number, got '5'"),
        ({"reward": {"weights": {"goal": float("nan")}}}, "reward.weights.goal: must be finite"),
        ({"train": {"foo": 1}}, "train.foo: unknown key (allowed: total_steps,"),
        ({"trian": {}}, "trian: unknown key (allowed: name, world,"),
        ({"lidar": {"beams": 0}}, "lidar.beams: must be greater than or equal to 1"),
        ({"lidar": {"range_min": 4.0}}, "lidar: range_min must be < range_max"),
        ({"env": {"dt": 0}}, "env.dt: must be greater than 0"),
        ({"env": {"previous_action": "no"}}, "env.previous_action: must be a valid boolean"),
        ({"env": {"previous_scan": 1}}, "env.previous_scan: must be a valid boolean"),
        ({"reward": {"weights": {"path_progress": "x"}}}, "reward.weights.path_progress: must be"),
        ({"world": {"preset": "moon"}}, "world.preset: unknown value 'moon' (allowed: cluttered,"),
        ({"world": {"preset": "empty", "path": "w.json"}}, "world: give exactly one of"),
        ({"world": {"inline": {"arena": {"width": -1, "height": 3}}}}, "world: arena.width"),
        ({"robot": {"preset": "car"}}, "robot.preset: unknown value 'car' (allowed: burger"),
        ({"reward": {"preset": "nope"}}, "reward.preset: unknown value 'nope'"),
        ({"reward": {"weights": {"speed": 1.0}}}, "reward.weights: unknown term 'speed'"),
        (
            {"algo": {"name": "dqn"}},
            "algo.name: unknown value 'dqn' (allowed: ddpg, ppo, sac, td3)",
        ),
        ({"algo": {"name": "sac", "lr": 1e-3}}, "algo.lr: unknown hyper-parameter for sac"),
        ({"algo": {"batch_size": 2.5}}, "algo.batch_size: must be an integer, got 2.5"),
        ({"algo": {"learning_rate": -1.0}}, "algo.learning_rate: must be > 0, got -1.0"),
        ({"algo": {"gamma": 1.5}}, "algo.gamma: must be in (0, 1], got 1.5"),
        (
            {"algo": {"name": "ppo", "normalize_obs": 1}},
            "algo.normalize_obs: must be true or false",
        ),
        # Lists element by element, optional (default None) fields by their annotated type.
        ({"algo": {"hidden": [-1, 16]}}, "algo.hidden[0]: must be > 0, got -1"),
        ({"algo": {"hidden": [16, "a"]}}, "algo.hidden[1]: must be an integer, got 'a'"),
        ({"algo": {"hidden": [16.5]}}, "algo.hidden[0]: must be an integer, got 16.5"),
        ({"algo": {"hidden": []}}, "algo.hidden: must not be empty"),
        ({"algo": {"hidden": "wide"}}, "algo.hidden: must be a list like [256, 256]"),
        ({"algo": {"target_entropy": "abc"}}, "algo.target_entropy: must be a number, got 'abc'"),
        ({"algo": {"learning_rate": "1e-3"}}, "algo.learning_rate: must be a number, got '1e-3'"),
        ({"algo": {"batch_size": "32"}}, "algo.batch_size: must be an integer, got '32'"),
        ({"algo": {"name": "ppo", "clip_range_vf": "x"}}, "algo.clip_range_vf: must be a number"),
        ({"algo": {"name": "ppo", "clip_range_vf": -0.1}}, "algo.clip_range_vf: must be > 0"),
        ({"algo": {"name": "ppo", "clip_range": 0}}, "algo.clip_range: must be > 0, got 0"),
        ({"algo": {"name": "ppo", "ent_coef": -0.01}}, "algo.ent_coef: must be >= 0, got -0.01"),
    ],
)
def test_bad_values_name_the_key(data, expected):
    with pytest.raises(ConfigError) as err:
        ExperimentConfig.from_dict(data)
    assert str(err.value).startswith(expected), str(err.value)
    assert "\n" not in str(err.value)


def test_numbers_keep_their_lenient_forms():
    """Ints stand in for floats and whole floats for ints (TOML `1e5`, a UI's 256.0)."""
    cfg = ExperimentConfig.from_dict(
        {
            "env": {"dt": 1},
            "train": {"total_steps": 1e5},
            "reward": {"weights": {"goal": 50}},
            "algo": {"learning_rate": 1, "hidden": [64.0, 64], "target_entropy": -2},
        }
    )
    assert cfg.env.dt == 1.0 and isinstance(cfg.env.dt, float)
    assert cfg.train.total_steps == 100_000 and isinstance(cfg.train.total_steps, int)
    assert cfg.reward.weights == {"goal": 50.0}
    assert cfg.algo.hparams == {"learning_rate": 1.0, "hidden": [64, 64], "target_entropy": -2.0}
    assert all(isinstance(h, int) for h in cfg.algo.hparams["hidden"])
    ppo = ExperimentConfig.from_dict({"algo": {"name": "ppo", "clip_range_vf": 0.2}})
    assert ppo.algo.hparams == {"clip_range_vf": 0.2}


def test_defaults_and_toml_round_trip(tmp_path, tiny_config):
    path = tmp_path / "exp.toml"
    path.write_text(tiny_config.to_toml())
    assert load_config(path) == tiny_config
    assert tiny_config.algo.hparams == {
        "hidden": [16, 16],
        "learning_starts": 100,
        "batch_size": 32,
    }
    assert ExperimentConfig.from_dict({}).algo.name == "sac"


def test_inline_world_round_trips_through_toml(tmp_path):
    from lab.sim import World

    world = World.preset("escape").to_dict()
    cfg = ExperimentConfig.from_dict({"world": {"inline": world}})
    path = tmp_path / "exp.toml"
    path.write_text(cfg.to_toml())
    assert load_config(path).make_world().to_dict() == World.from_dict(world).to_dict()


def test_inline_world_with_random_start_and_goal_round_trips(tmp_path):
    from lab.sim import World

    world = {**World.preset("cluttered").to_dict(), "start": None, "goal": None}
    path = tmp_path / "exp.toml"
    path.write_text(ExperimentConfig.from_dict({"world": {"inline": world}}).to_toml())
    loaded = load_config(path).make_world()
    assert loaded.start is None and loaded.goal is None
    assert loaded.to_dict() == World.from_dict(world).to_dict()


def test_overrides_use_dotted_keys_and_validate(tiny_config):
    cfg = tiny_config.with_overrides({"algo.learning_rate": 1e-3, "reward.weights.progress": 20})
    assert cfg.algo.hparams["learning_rate"] == 1e-3
    assert cfg.reward.weights == {"progress": 20.0}
    assert cfg.env_kwargs()["reward"]["progress"] == 20.0
    assert tiny_config.algo.hparams.get("learning_rate") is None  # the original is unchanged
    with pytest.raises(ConfigError, match=r"^train\.num_envs: must be greater"):
        tiny_config.with_overrides({"train.num_envs": -2})
    with pytest.raises(ConfigError, match=r"^algo\.name: is a value, not a table"):
        tiny_config.with_overrides({"algo.name.x": 1})


def test_the_geodesic_preset_and_path_progress_weight(tiny_config):
    cfg = tiny_config.with_overrides({"reward.preset": "geodesic"})
    weights = cfg.env_kwargs()["reward"]
    assert weights["path_progress"] == 30.0 and "progress" not in weights
    cfg = tiny_config.with_overrides({"reward.weights.path_progress": 5.0})
    assert cfg.env_kwargs()["reward"]["path_progress"] == 5.0


def test_world_path_is_relative_to_the_toml_and_inlined_when_resolved(tmp_path):
    from lab.sim import World

    (tmp_path / "worlds").mkdir()
    World.preset("escape").save(tmp_path / "worlds" / "w.json")
    (tmp_path / "exp.toml").write_text('[world]\npath = "worlds/w.json"\n')
    cfg = load_config(tmp_path / "exp.toml")
    assert Path(cfg.world.path).is_absolute()
    resolved = cfg.resolved()
    assert resolved.world.path is None
    assert resolved.world.inline == json.loads(World.preset("escape").to_json())


def test_a_config_trains_the_mixed_preset_on_mixed_presets_layouts() -> None:
    cfg = ExperimentConfig.from_dict({"world": {"preset": "mixed", "generator": "mixed_presets"}})
    assert cfg.make_world().generator == "mixed_presets"
    assert cfg.resolved().make_world().generator == "mixed_presets"
    with pytest.raises(ConfigError, match=r"^world\.generator: applies to a procedural world only"):
        ExperimentConfig.from_dict({"world": {"preset": "escape", "generator": "mixed_presets"}})
    with pytest.raises(ConfigError, match=r"^world\.generator: unknown generator 'maze'"):
        ExperimentConfig.from_dict({"world": {"preset": "mixed", "generator": "maze"}})


def test_file_errors_are_one_line(tmp_path):
    with pytest.raises(FileNotFoundError, match="experiment file not found"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[train\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    missing_world = tmp_path / "w.toml"
    missing_world.write_text('[world]\npath = "nowhere.json"\n')
    with pytest.raises(ConfigError, match=r"w\.toml: world"):
        load_config(missing_world)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_shipped_examples_load(path):
    cfg = load_config(path)
    assert cfg.train.total_steps > 0
    cfg.make_world()


def test_a_search_table_is_left_to_lab_tune(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text(
        '[algo]\nname = "td3"\n'
        '[search]\n"algo.learning_rate" = { type = "float", low = 1e-4, high = 1e-3 }\n'
    )
    assert load_config(path).algo.name == "td3"
