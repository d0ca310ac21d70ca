"""Animated GIFs of a policy driving, drawn from the simulator with matplotlib (no browser).

`render_episodes` runs a checkpoint's deterministic policy for a few seeded episodes in a
world, with the env settings the policy was trained with (`checkpoint_config`), and writes one
GIF: the arena, the obstacles where they are at each step (moving ones move), the goal and its
radius, the LiDAR rays, the robot's footprint and heading, and the path driven so far. Each
episode's last frame, its outcome in the title, is held a little longer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lab.server import eval_sets
from lab.server.checkpoint import checkpoint_config, load_policy
from lab.server.errors import ParameterError
from lab.server.evaluate import check_episode_set, episode_seed, resolve_worlds

_HOLD = 8  # an episode's last frame stays up this many frame durations
MAX_FIRST = 1_000_000  # the latest episode index a GIF may start at


@dataclass
class RenderedEpisode:
    """What one rendered episode did."""

    seed: int
    outcome: str
    steps: int


def render_episodes(
    checkpoint: str | Path,
    out: str | Path,
    *,
    world: Any = None,
    episodes: int = 1,
    seed: int = 0,
    every: int = 2,
    speed: float = 1.0,
    size_px: int = 360,
    eval_set: str | None = None,
    first: int = 0,
) -> list[RenderedEpisode]:
    """Drive `episodes` seeded episodes of the checkpoint's policy and write them as one GIF.

    `world` is a preset, world JSON, folder or World (default: the checkpoint's evaluation
    world); episode i uses `reset(seed=episode_seed(seed, i))` like `evaluate`, so a GIF shows
    episodes of the same held-out set `lab eval --seed` measures. `every` keeps every n-th
    step as a frame (smaller files); `speed` is playback speed relative to sim time.
    ``eval_set`` (instead of ``world``) draws episodes of a named held-out set
    (lab.server.eval_sets: its worlds and imposed settings), as ``lab eval --eval-set``.
    ``first`` skips to episode ``first`` of that stream (episodes ``first`` to
    ``first + episodes - 1``: one episode `lab eval` reports can be drawn alone).
    """
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")

    _check(episodes=episodes, seed=seed, every=every, speed=speed, first=first)
    if eval_set is not None and world is not None:
        raise ParameterError("eval_set", "give either a world or an eval set, not both")
    chosen = None if eval_set is None else eval_sets.eval_set(eval_set)
    cfg = checkpoint_config(checkpoint)
    if cfg.is_gym:
        raise ValueError(
            f"{checkpoint}: trained on Gymnasium env {cfg.env.id!r}; lab render draws the "
            "navigation env only"
        )
    policy = load_policy(checkpoint)
    if chosen is not None:
        cfg, world = chosen.configure(cfg), chosen.worlds()
    worlds = resolve_worlds(world) if world is not None else cfg.make_eval_worlds()
    env = cfg.make_eval_env(worlds[0])
    canvas = _Canvas(size_px, cfg.env.goal_radius)
    frames: list[np.ndarray] = []
    last_frames: list[int] = []
    done: list[RenderedEpisode] = []
    try:
        for i in range(first, first + episodes):
            ep_seed = episode_seed(seed, i)
            obs, info = env.reset(seed=ep_seed, options={"world": worlds[i % len(worlds)]})
            path = [info["pose"][:2]]
            step, outcome = 0, None
            frames.append(canvas.draw(env, info, path, f"episode {i + 1}: t = 0.0 s"))
            while outcome is None:
                obs, _, terminated, truncated, info = env.step(policy.act(obs))
                step += 1
                path.append(info["pose"][:2])
                if terminated or truncated:
                    outcome = info["outcome"] or ("timeout" if truncated else "collision")
                if outcome is not None or step % every == 0:
                    title = f"episode {i + 1}: t = {step * cfg.env.dt:.1f} s"
                    if outcome is not None:
                        title += f" — {outcome}"
                    frames.append(canvas.draw(env, info, path, title))
            last_frames.append(len(frames) - 1)
            done.append(RenderedEpisode(ep_seed, outcome, step))
    finally:
        env.close()
        canvas.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    frame_ms = 1000.0 * every * cfg.env.dt / speed
    durations = [frame_ms] * len(frames)
    for i in last_frames:
        durations[i] = frame_ms * _HOLD
    imageio.mimsave(out, frames, duration=durations, loop=0)
    return done


def _check(*, episodes: int, seed: int, every: int, speed: float, first: int) -> None:
    """A ParameterError naming the first argument out of its range."""
    check_episode_set(episodes, seed)
    if not 0 <= first <= MAX_FIRST:
        raise ParameterError("first", f"must be in 0..{MAX_FIRST}, got {first}")
    if every < 1:
        raise ParameterError("every", f"must be >= 1, got {every}")
    if not (speed > 0 and math.isfinite(speed)):
        raise ParameterError("speed", f"must be a finite number > 0, got {speed}")


class _Canvas:
    """One matplotlib figure redrawn per frame and read back as an RGB array."""

    def __init__(self, size_px: int, goal_radius: float) -> None:
        import matplotlib.pyplot as plt

        self._plt = plt
        self.goal_radius = goal_radius
        dpi = 72
        self.fig = plt.figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
        self.ax = self.fig.add_axes((0.02, 0.02, 0.96, 0.9))

    def draw(self, env: Any, info: dict[str, Any], path: list, title: str) -> np.ndarray:
        from matplotlib.patches import Circle as CirclePatch
        from matplotlib.patches import Polygon as PolygonPatch
        from matplotlib.patches import Rectangle

        ax = self.ax
        ax.clear()
        sim_env = env.unwrapped
        arena = sim_env.world.arena
        hw, hh = arena.width / 2, arena.height / 2
        ax.add_patch(Rectangle((-hw, -hh), arena.width, arena.height, fill=False, lw=2, ec="k"))
        for ob in sim_env.current_obstacles():
            if ob.kind == "circle":
                ax.add_patch(CirclePatch((ob.x, ob.y), ob.radius, fc="0.45", ec="k"))
            elif len(ob.vertices()) >= 3:
                ax.add_patch(PolygonPatch(ob.vertices(), closed=True, fc="0.45", ec="k"))
            else:
                (x1, y1), (x2, y2) = ob.vertices()
                ax.plot([x1, x2], [y1, y2], color="k", lw=2)
        gx, gy = sim_env.goal
        ax.add_patch(CirclePatch((gx, gy), self.goal_radius, fc=(0.2, 0.8, 0.2, 0.3), ec="g"))
        ax.plot([gx], [gy], marker="*", color="g", ms=12)
        x, y, yaw = info["pose"]
        angles = yaw + np.asarray(sim_env.beam_angles, dtype=np.float64)
        ranges = np.asarray(info["ranges"], dtype=np.float64)
        for a, r in zip(angles, ranges, strict=True):
            ax.plot([x, x + r * math.cos(a)], [y, y + r * math.sin(a)], color="r", lw=0.4)
        p = np.asarray(path)
        ax.plot(p[:, 0], p[:, 1], color="b", lw=1.2)
        radius = sim_env.robot.radius
        ax.add_patch(CirclePatch((x, y), radius, fc="c", ec="b"))
        ax.plot([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)], color="k")
        ax.set_xlim(-hw - 0.1, hw + 0.1)
        ax.set_ylim(-hh - 0.1, hh + 0.1)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=10)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self._plt.close(self.fig)
