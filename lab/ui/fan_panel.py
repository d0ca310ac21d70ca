"""The "Trajectory fan" folder: N rollouts from the current start drawn at once on the floor.

Each path is a polyline coloured by how its episode ended (green goal, red collision, amber
timeout), all in one line-segments node. "Start jitter" drives the policy on screen from N
starts scattered around the start (σ in metres and degrees); "Stochastic" drives N episodes from
the exact start with the driving checkpoint's policy sampling its trained distribution. The start
and goal are the world's fixed ones, else those of the episode playing. Like the stress map, the
fan is recomputed in the background whenever the world, the policy or the start/goal changes;
"New draw" draws other jitters or noise (a new seed).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import viser

from lab.server import Fan, LatestOnly, StressMap, load_policy, trajectory_fan
from lab.sim import World
from lab.ui.notify import guarded
from lab.ui.playback import Player
from lab.ui.stress_panel import set_if_changed
from lab.ui.world_doc import WorldDoc

log = logging.getLogger(__name__)

MODES = ("Start jitter", "Stochastic")
PATH_COLORS = {
    StressMap.CODES["goal"]: (20, 150, 60),
    StressMap.CODES["collision"]: (215, 48, 39),
    StressMap.CODES["timeout"]: (235, 150, 20),
}
PATH_Z = 0.02


def fan_segments(fan: Fan) -> tuple[np.ndarray, np.ndarray]:
    """Every path's steps as line segments [S, 2, 3] and their colours [S, 2, 3] (uint8) by
    the episode's outcome; an episode contributes its ``steps`` segments."""
    paths, steps = fan.runs.paths, fan.runs.steps
    assert paths is not None
    segs, colors = [], []
    for b in range(paths.shape[1]):
        xy = paths[: steps[b] + 1, b]
        if len(xy) < 2:
            continue
        seg = np.zeros((len(xy) - 1, 2, 3), dtype=np.float32)
        seg[:, 0, :2], seg[:, 1, :2] = xy[:-1], xy[1:]
        seg[:, :, 2] = PATH_Z
        segs.append(seg)
        rgb = np.array(PATH_COLORS[int(fan.runs.outcome[b])], dtype=np.uint8)
        colors.append(np.broadcast_to(rgb, seg.shape).copy())
    if not segs:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    return np.concatenate(segs), np.concatenate(colors)


@dataclass(frozen=True)
class FanRequest:
    """What a fan depends on (compared by identity for the policy and world)."""

    stochastic: bool
    policy: Any
    path: Path | None
    world: World
    start: tuple[tuple[str, float], ...]
    goal: tuple[tuple[str, float], ...]
    env_kwargs: tuple[tuple[str, Any], ...]
    n: int
    jitter_m: float
    jitter_deg: float
    seed: int

    def same_as(self, other: FanRequest | None) -> bool:
        return (
            other is not None
            and self.policy is other.policy
            and self.world is other.world
            and (self.stochastic, self.path, self.start, self.goal, self.env_kwargs)
            == (other.stochastic, other.path, other.start, other.goal, other.env_kwargs)
            and (self.n, self.jitter_m, self.jitter_deg, self.seed)
            == (other.n, other.jitter_m, other.jitter_deg, other.seed)
        )


class FanPanel:
    """The fan's controls, its background computation and its line-segments node.

    ``checkpoint()`` names the file the driving policy came from (None for a scripted or no
    policy): "Stochastic" samples that checkpoint's distribution."""

    def __init__(
        self,
        server: viser.ViserServer,
        player: Player,
        doc: WorldDoc,
        checkpoint: Callable[[], Path | None] = lambda: None,
        debounce_s: float = 0.25,
    ) -> None:
        self._server = server
        self._player = player
        self._doc = doc
        self._checkpoint = checkpoint
        self._requested: FanRequest | None = None
        self._seed = 0
        self._samplers: dict[Path, Any] = {}
        self.fan: Fan | None = None
        self.fans_drawn = 0
        self._lines: viser.LineSegmentsHandle | None = None
        self._lock = threading.Lock()  # refresh runs on GUI, world-change and poller threads
        gui = server.gui
        with gui.add_folder("Trajectory fan"):
            self.show = gui.add_checkbox("Show fan", False)
            self.mode = gui.add_dropdown("Spread by", MODES)
            self.rollouts = gui.add_slider("Rollouts", 2, 64, 1, 16)
            self.jitter_m = gui.add_slider("Jitter (m)", 0.0, 0.5, 0.01, 0.1)
            self.jitter_deg = gui.add_slider("Jitter (°)", 0.0, 45.0, 1.0, 15.0)
            self.redraw = gui.add_button("New draw")
            self.status_md = gui.add_markdown("")
        for handle in (self.show, self.mode, self.rollouts, self.jitter_m, self.jitter_deg):
            handle.on_update(guarded(server, "Trajectory fan")(lambda _: self.refresh()))
        self.redraw.on_click(guarded(server, "Trajectory fan")(self._on_redraw))
        self._worker: LatestOnly[FanRequest, Fan] = LatestOnly(
            self._compute,
            self._arrived,
            debounce_s=debounce_s,
            on_error=self._failed,
            name="lab-fan",
        )
        doc.subscribe(lambda world, data: self.refresh())

    def request(self) -> FanRequest | None:
        """The fan the settings ask for now (None: hidden, or no policy)."""
        policy = self._player.policy
        if not self.show.value or policy is None:
            return None
        stochastic = self.mode.value == "Stochastic"
        world = self._doc.world
        start, goal = self._player.episode
        if world.start is not None:
            start = world.start.to_dict()
        if world.goal is not None:
            goal = world.goal.to_dict()
        if world.procedural:
            world = self._player.env.unwrapped.world  # the layout on screen
        return FanRequest(
            stochastic=stochastic,
            policy=policy,
            path=self._checkpoint() if stochastic else None,
            world=world,
            start=tuple(sorted(start.items())),
            goal=tuple(sorted(goal.items())),
            env_kwargs=tuple(sorted(self._player.env_kwargs.items())),
            n=int(self.rollouts.value),
            jitter_m=0.0 if stochastic else float(self.jitter_m.value),
            jitter_deg=0.0 if stochastic else float(self.jitter_deg.value),
            seed=self._seed,
        )

    def refresh(self) -> None:
        """Recompute when anything the fan depends on changed (the app also calls this at its
        poll rate, which catches a new policy or a new episode's start)."""
        with self._lock:
            self._refresh()

    def _refresh(self) -> None:
        stochastic = self.mode.value == "Stochastic"
        set_if_changed(self.jitter_m, "disabled", stochastic)
        set_if_changed(self.jitter_deg, "disabled", stochastic)
        request = self.request()
        if request is None or (request.stochastic and request.path is None):
            if self._requested is not None or self.fan is not None:
                self._requested = None
                self._worker.cancel()
                self._draw(None)
            if request is not None:
                why = "Stochastic needs a checkpoint driving (not a script)."
            else:
                why = "" if not self.show.value else "No policy is driving."
            set_if_changed(self.status_md, "content", why)
            return
        if request.same_as(self._requested):
            return
        self._requested = request
        self.status_md.content = "Computing…"
        self._worker.submit(request)

    poll = refresh

    def _on_redraw(self, _: Any) -> None:
        self._seed += 1
        self.refresh()

    def _compute(self, request: FanRequest, cancel: Callable[[], bool]) -> Fan | None:
        policy = request.policy
        if request.stochastic:
            assert request.path is not None
            policy = load_policy(request.path, deterministic=False, seed=request.seed)
        return trajectory_fan(
            policy,
            request.world,
            dict(request.start),
            dict(request.goal),
            request.n,
            dict(request.env_kwargs),
            jitter_m=request.jitter_m,
            jitter_rad=float(np.radians(request.jitter_deg)),
            seed=request.seed,
            cancel=cancel,
        )

    def _arrived(self, request: FanRequest, fan: Fan) -> None:
        if not request.same_as(self._requested):
            return
        self.fan = fan
        self._draw(fan)
        n = len(fan.starts)
        how = "sampled actions" if request.stochastic else "jittered starts"
        self.status_md.content = (
            f"{n} rollouts ({how}): goal **{fan.count('goal')}** · "
            f"collision **{fan.count('collision')}** · timeout **{fan.count('timeout')}**"
        )
        self.fans_drawn += 1

    def _failed(self, request: FanRequest, err: Exception) -> None:
        log.info("trajectory fan: %s", err)
        if request.same_as(self._requested):
            self._draw(None)
            self.status_md.content = f"Not computed: {err}"

    def _draw(self, fan: Fan | None) -> None:
        if fan is None:
            self.fan = None
            if self._lines is not None:
                self._lines.visible = False
            return
        segs, colors = fan_segments(fan)
        self._lines = self._server.scene.add_line_segments(
            "/stress/fan", segs, colors, thickness=2.0, thickness_units="screen"
        )

    def close(self) -> None:
        """Stop the background worker."""
        self._worker.close()
