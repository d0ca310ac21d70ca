"""`lab render`: a GIF of a policy driving, drawn from the simulator."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import pytest

from lab.cli import main
from lab.server import train_config
from lab.server.config import ExperimentConfig
from lab.server.render import render_episodes

TINY = {
    "world": {"preset": "cluttered"},
    "env": {"max_episode_steps": 40},
    "algo": {"name": "sac", "hidden": [16, 16], "learning_starts": 100, "batch_size": 32},
    "train": {"total_steps": 200, "num_envs": 4, "eval_episodes": 0},
}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A barely trained policy: rendering needs a checkpoint, not a good driver."""
    runs = tmp_path_factory.mktemp("runs")
    result = train_config(ExperimentConfig.from_dict(TINY), runs_dir=runs, name="render")
    return result.run.latest_checkpoint()


def test_render_writes_one_frame_per_kept_step(checkpoint: Path, tmp_path: Path) -> None:
    out = tmp_path / "ep.gif"
    done = render_episodes(checkpoint, out, episodes=2, seed=3, every=5, size_px=120)
    assert [ep.outcome in ("goal", "collision", "timeout") for ep in done] == [True, True]
    frames = imageio.mimread(out)
    # per episode: the reset frame, every 5th step and the final step
    expected = sum(1 + ep.steps // 5 + (ep.steps % 5 != 0) for ep in done)
    assert len(frames) == expected
    assert frames[0].shape == (120, 120, 3)


def test_render_is_seeded(checkpoint: Path, tmp_path: Path) -> None:
    a = render_episodes(checkpoint, tmp_path / "a.gif", seed=7, every=10, size_px=80)
    b = render_episodes(checkpoint, tmp_path / "b.gif", seed=7, every=10, size_px=80)
    assert a == b


def test_first_draws_that_episode_of_the_stream_alone(checkpoint: Path, tmp_path: Path) -> None:
    three = render_episodes(checkpoint, tmp_path / "a.gif", episodes=3, seed=5, every=10)
    third = render_episodes(checkpoint, tmp_path / "b.gif", seed=5, every=10, first=2)
    assert third == three[2:]


def test_render_cli(checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "cli.gif"
    assert main(["render", str(checkpoint), "-o", str(out), "--every", "10"]) == 0
    assert out.is_file() and str(out) in capsys.readouterr().out


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"episodes": 0}, r"^episodes: must be >= 1, got 0"),
        ({"seed": -1}, r"^seed: must be in 0\.\.2147483647, got -1"),
        ({"seed": 2**31}, r"^seed: must be in 0\.\.2147483647, got 2147483648"),
        ({"every": 0}, r"^every: must be >= 1, got 0"),
        ({"speed": 0.0}, r"^speed: must be a finite number > 0, got 0\.0"),
        ({"speed": float("inf")}, r"^speed: must be a finite number > 0, got inf"),
        ({"first": -1}, r"^first: must be in 0\.\.1000000, got -1"),
    ],
)
def test_render_rejects_bad_arguments(checkpoint: Path, tmp_path: Path, bad, message) -> None:
    out = tmp_path / "x.gif"
    with pytest.raises(ValueError, match=message):
        render_episodes(checkpoint, out, **bad)
    assert not out.exists()
