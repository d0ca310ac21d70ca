"""`[train] stop_at_success` and `[train] init_from` on tiny real runs."""

from __future__ import annotations

import pytest
import torch

from lab.server import ConfigError, ExperimentConfig, create_run, load_checkpoint, train_config


def _cfg(tiny_dict, **train) -> ExperimentConfig:
    tiny_dict["train"].update(train)
    return ExperimentConfig.from_dict(tiny_dict)


# A straight 1.1 m lane to a fixed goal: a tiny SAC's deterministic policy reaches it at some
# evaluations and not at others, so the first success comes after a few failed evaluations.
LANE = {
    "version": 1, "name": "lane", "procedural": False, "arena": {"width": 3.0, "height": 3.0},
    "obstacles": [], "start": {"x": -0.6, "y": 0.0, "yaw": 0.0}, "goal": {"x": 0.5, "y": 0.0},
}  # fmt: skip


def test_stop_at_success_stops_at_the_first_evaluation_at_or_above_it(tmp_path, tiny_dict):
    tiny_dict["world"] = {"inline": LANE}
    tiny_dict["env"]["max_episode_steps"] = 150
    schedule = {"eval_every": 100, "total_steps": 2000, "eval_episodes": 1}
    full = train_config(_cfg(tiny_dict, **schedule), runs_dir=tmp_path)
    rates = full.run.evals()["success_rate"].tolist()
    first = rates.index(1.0)
    assert first >= 1 and rates[:first] == [0.0] * first, rates
    stopped = train_config(_cfg(tiny_dict, **schedule, stop_at_success=0.5),
                           runs_dir=tmp_path / "stop")  # fmt: skip
    evals = stopped.run.evals()
    assert evals["success_rate"].tolist() == rates[: first + 1]
    assert (stopped.status, stopped.reason) == ("finished", "stop_at_success")
    assert stopped.step == evals["step"].iloc[-1] == 100 * (first + 1)
    assert stopped.run.status()["status"] == "finished"
    assert [s for s, _ in stopped.run.checkpoints()][-1] == stopped.step
    assert load_checkpoint(stopped.run.best_checkpoint())["step"] == stopped.step


def test_stop_at_success_needs_evaluations_and_a_rate_in_range(tiny_dict):
    with pytest.raises(ConfigError, match=r"train.stop_at_success: needs evaluations"):
        _cfg(tiny_dict, stop_at_success=0.9, eval_episodes=0)
    with pytest.raises(ConfigError, match=r"train.stop_at_success"):
        _cfg(tiny_dict, stop_at_success=1.5)
    gym = {"env": {"id": "Pendulum-v1"}, "train": {"stop_at_success": 0.9}}
    with pytest.raises(ConfigError, match=r"train.stop_at_success: applies to the navigation"):
        ExperimentConfig.from_dict(gym)


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_init_from_starts_from_exactly_the_source_weights(tmp_path, tiny_dict, algo):
    if algo == "ppo":
        tiny_dict["algo"] = {"name": "ppo", "hidden": [16, 16], "n_steps": 50, "batch_size": 50}
    source = train_config(_cfg(tiny_dict), runs_dir=tmp_path).run
    src = load_checkpoint(source.best_checkpoint())["agent"]["components"]
    # The checkpoint after the first vector step comes before any gradient update (SAC warms
    # up for 100 steps, PPO's first rollout ends at 200), so it holds the weights it started from.
    short = {"total_steps": 200, "checkpoint_every": 4, "eval_episodes": 0, "seed": 7}
    warm = train_config(_cfg(tiny_dict, init_from=source.id, **short), runs_dir=tmp_path)
    (first, path), *_ = warm.run.checkpoints()
    assert first == 4
    got = load_checkpoint(path)["agent"]["components"]
    nets = ["model"] if algo == "ppo" else ["actor", "critic", "critic_target", "temperature"]
    for name in nets:
        assert src[name].keys() == got[name].keys()
        for key, value in src[name].items():
            assert torch.equal(got[name][key], value), f"{name}.{key}"
    if algo == "ppo":  # the normaliser goes on from the source's statistics (4 more samples)
        assert got["obs_rms"]["count"] == pytest.approx(src["obs_rms"]["count"] + 4)
    optim = "optim" if algo == "ppo" else "critic_optim"
    assert got[optim]["state"] == {}, "the optimiser starts afresh"
    fresh = train_config(_cfg(tiny_dict, init_from=None, **short), runs_dir=tmp_path).run
    other = load_checkpoint(fresh.checkpoints()[0][1])["agent"]["components"]
    key = next(iter(src[nets[0]]))
    assert not torch.equal(other[nets[0]][key], src[nets[0]][key]), "scratch differs"


def test_init_from_refuses_a_mismatch_naming_both_specs_before_a_folder_exists(tmp_path, tiny_dict):
    source = train_config(_cfg(tiny_dict), runs_dir=tmp_path).run
    tiny_dict["lidar"] = {"beams": 24}
    with pytest.raises(
        ValueError, match=r"observation.beams=36; this run has observation.beams=24"
    ):
        create_run(_cfg(tiny_dict, init_from=source.id), runs_dir=tmp_path, name="other")
    assert not (tmp_path / "other").exists()
    tiny_dict.pop("lidar")
    tiny_dict["algo"]["name"] = "td3"
    with pytest.raises(ValueError, match=r"trained by sac, this run uses td3"):
        create_run(_cfg(tiny_dict, init_from=source.id), runs_dir=tmp_path, name="other")
    tiny_dict["algo"]["name"] = "sac"
    tiny_dict["algo"]["hidden"] = [32, 32]
    with pytest.raises(ValueError, match=r"hidden layers \[16, 16\], this run \[32, 32\]"):
        create_run(_cfg(tiny_dict, init_from=source.id), runs_dir=tmp_path, name="other")
    with pytest.raises(FileNotFoundError, match=r"train.init_from: policy 'nope': not a"):
        create_run(_cfg(tiny_dict, init_from="nope"), runs_dir=tmp_path, name="other")


def test_a_warm_start_takes_the_source_network_and_fine_tunes_with_the_warm_start_recipe():
    """The shipped policy into the SAC recipe: its network sizes (what its weights need), the
    recipe's other settings, and finetune.toml's fine-tuning step size and no random warm-up."""
    from lab.server.checkpoint import checkpoint_config
    from lab.server.policies import shipped_policy
    from lab.server.recipes import recipe_dict, warm_start_algo
    from lab.server.warm_start import with_source_settings

    source = checkpoint_config(shipped_policy("default").path)
    data = with_source_settings(recipe_dict("sac"), source)
    cfg = ExperimentConfig.from_dict(data)
    warm, recipe = warm_start_algo("sac"), recipe_dict("sac")["algo"]
    assert cfg.algo.hparams["hidden"] == source.algo.hparams["hidden"]
    assert cfg.algo.hparams["n_step"] == recipe["n_step"]
    assert (warm["learning_rate"], warm["learning_starts"]) != (
        recipe["learning_rate"],
        recipe["learning_starts"],
    )
    assert cfg.algo.hparams["learning_rate"] == warm["learning_rate"]
    assert cfg.algo.hparams["learning_starts"] == warm["learning_starts"] == 0
    assert warm_start_algo("td3") == recipe_dict("td3")["algo"]  # no table: its recipe
