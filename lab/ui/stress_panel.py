"""The "Stress map" folder: where the policy on screen fails in the world being edited.

The map (lab.server's `stress_map` / `goal_map`) is painted on the floor as one image:

- **Starts → goal**: every collision-free cell of the grid is a start; its episode to the current
  goal (the world's fixed goal, else the goal of the episode playing) colours it. Each cell is
  cut into one wedge per start heading, the wedge pointing where the robot faces: green reaching
  the goal (dark: fast, pale: slow, by time to goal), red colliding, amber timing out. Cells where
  the robot does not fit stay bare.
- **Goals from start**: every collision-free cell is a goal for the current start (the world's
  fixed start, else the episode's), one colour per cell.

The overall success rate and the counts are in the panel. The map is recomputed by itself in a
background thread (`LatestOnly`, debounced) whenever the world, the policy, the robot or the
current goal (start) changes, so dragging an obstacle repaints where the policy now fails about
a second later while playback goes on; a newer edit cancels a computation under way.

Clicking a cell replays its episode in the player, exactly (the map keeps every episode's
actions), from the wedge clicked; afterwards the policy drives on.

The map drives the policy as the player has it: with "Deterministic" unticked it is one sample
per start (and its replays repeat that sample). In a world with random start/goal the current
goal (start) is the episode's, so the map follows each new episode.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from lab.server import GridSpec, LatestOnly, StressMap, goal_map, stress_map
from lab.sim import World
from lab.ui.notify import guarded, notify
from lab.ui.playback import Player
from lab.ui.shapes import floor_point
from lab.ui.world_doc import WorldDoc

log = logging.getLogger(__name__)

MODES = {"Off": None, "Starts → goal": "start", "Goals from start": "goal"}
PX_PER_CELL = 12
FLOOR_Z = 0.001  # between the floor grid (z = -0.001) and the start and goal markers
FAST_GOAL = np.array([0, 105, 40], dtype=np.float32)
SLOW_GOAL = np.array([190, 238, 170], dtype=np.float32)
COLORS = {StressMap.CODES["collision"]: (215, 48, 39), StressMap.CODES["timeout"]: (245, 170, 30)}
BLOCKED = StressMap.BLOCKED
ALPHA = 215
LEGEND = (
    "<span style='color:#006928'>■</span> goal (darker: sooner) · "
    "<span style='color:#d73027'>■</span> collision · "
    "<span style='color:#f5aa1e'>■</span> timeout · bare: the robot does not fit"
)


def set_if_changed(handle: Any, attr: str, value: Any) -> None:
    """Assign a GUI prop only when it changes (each assignment is a message to every tab)."""
    if getattr(handle, attr) != value:
        setattr(handle, attr, value)


def cell_colors(m: StressMap) -> np.ndarray:
    """RGBA uint8 [ny, nx, H, 4] of each episode (alpha 0 where blocked)."""
    t = np.clip(m.steps / max(m.max_steps, 1), 0.0, 1.0)[..., None]
    rgb = FAST_GOAL * (1 - t) + SLOW_GOAL * t
    for code, color in COLORS.items():
        rgb = np.where((m.outcome == code)[..., None], np.array(color, np.float32), rgb)
    alpha = np.where(m.outcome == BLOCKED, 0, ALPHA)[..., None]
    return np.concatenate([rgb, alpha], axis=-1).astype(np.uint8)


def wedge_index(dx: np.ndarray, dy: np.ndarray, headings: int) -> np.ndarray:
    """Which heading's wedge a point (dx, dy) from a cell's centre is in (the wedge of heading
    k is centred on angle 2πk/H)."""
    if headings == 1:
        return np.zeros(np.shape(dx), dtype=np.int64)
    step = 2 * math.pi / headings
    return np.round(np.arctan2(dy, dx) / step).astype(np.int64) % headings


def paint(m: StressMap, px: int = PX_PER_CELL) -> np.ndarray:
    """The map as an RGBA image [ny·px, nx·px, 4], each cell cut into wedges by heading, with
    a 1-pixel bare seam between cells. Row 0 is the arena's −y edge: viser lays an image's
    first row along the plane's −y side (seen from above, checked in headless Chromium)."""
    ny, nx, h = m.outcome.shape
    colors = cell_colors(m)
    u = (np.arange(px) + 0.5) / px - 0.5  # pixel centres in a cell, -0.5..0.5
    dx, dy = np.meshgrid(u, u)  # rows go with +y, columns with +x
    k = wedge_index(dx, dy, h)  # [px, px]
    tiles = colors[:, :, k]  # [ny, nx, px, px, 4]
    tiles[:, :, [0, -1], :, 3] = 0
    tiles[:, :, :, [0, -1], 3] = 0
    image = tiles.transpose(0, 2, 1, 3, 4).reshape(ny * px, nx * px, 4)
    return np.ascontiguousarray(image)


def summary(m: StressMap) -> str:
    """The panel's line for a map: success rate, counts, cells, time."""
    if m.episodes == 0:
        return "No cell where the robot fits: nothing to roll out."
    what = "starts" if m.kind == "start" else "goals"
    fixed = f"to the goal at ({m.fixed['x']:.2f}, {m.fixed['y']:.2f})"
    if m.kind == "goal":
        fixed = f"from the start at ({m.fixed['x']:.2f}, {m.fixed['y']:.2f})"
    heads = f" × {len(m.yaws)} headings" if m.kind == "start" and len(m.yaws) > 1 else ""
    cells = int(np.count_nonzero(m.outcome[..., 0]))
    return (
        f"**Success {m.success_rate:.0%}** of {m.episodes} episodes ({cells} {what}{heads}) "
        f"{fixed} · "
        f"goal {m.count('goal')} · collision {m.count('collision')} · "
        f"timeout {m.count('timeout')} · {m.wall_s:.1f} s"
    )


@dataclass(frozen=True)
class Request:
    """Everything a map depends on; a new one differing in any field recomputes."""

    kind: str
    policy: Any
    world: World
    fixed: tuple[tuple[str, float], ...]
    env_kwargs: tuple[tuple[str, Any], ...]
    grid: GridSpec

    def same_as(self, other: Request | None) -> bool:
        return (
            other is not None
            and self.kind == other.kind
            and self.policy is other.policy
            and self.world is other.world
            and self.fixed == other.fixed
            and self.env_kwargs == other.env_kwargs
            and self.grid == other.grid
        )


class StressPanel:
    """The map's controls, the background recomputation and the floor image.

    ``busy()`` says whether floor clicks belong to someone else now (the editor placing an
    obstacle): then a click on the map replays nothing."""

    def __init__(
        self,
        server: viser.ViserServer,
        player: Player,
        doc: WorldDoc,
        busy: Callable[[], bool] = lambda: False,
        debounce_s: float = 0.15,
    ) -> None:
        self._server = server
        self._player = player
        self._doc = doc
        self._busy = busy
        self._requested: Request | None = None
        self.map: StressMap | None = None
        self.computed_at = 0.0  # time.monotonic() when the map on the floor arrived
        self.maps_drawn = 0
        self._image: viser.ImageHandle | None = None
        self._frozen: tuple[World, World] | None = None  # (episode layout, its fixed copy)
        self._lock = threading.Lock()  # refresh runs on GUI, world-change and poller threads
        gui = server.gui
        with gui.add_folder("Stress map"):
            self.mode = gui.add_dropdown("Map", tuple(MODES), initial_value="Off")
            self.cells = gui.add_slider("Cells per side", 8, 40, 1, 24)
            self.headings = gui.add_slider("Headings", 1, 8, 1, 4)
            self.status_md = gui.add_markdown("Off: choose a map to see where the policy fails.")
            self.legend_md = gui.add_markdown(LEGEND, visible=False)
        self.mode.on_update(guarded(server, "Stress map")(lambda _: self.refresh()))
        self.cells.on_update(guarded(server, "Cells per side")(lambda _: self.refresh()))
        self.headings.on_update(guarded(server, "Headings")(lambda _: self.refresh()))
        self._worker: LatestOnly[Request, StressMap] = LatestOnly(
            self._compute,
            self._arrived,
            debounce_s=debounce_s,
            on_error=self._failed,
            name="lab-stress-map",
        )
        doc.subscribe(lambda world, data: self.refresh())

    # --- what to compute -------------------------------------------------------------------

    def request(self) -> Request | None:
        """The map the panel's settings ask for now (None: off or no policy)."""
        kind = MODES[self.mode.value]
        policy = self._player.policy
        if kind is None or policy is None:
            return None
        world = self._layout()
        start, goal = self._player.episode
        if kind == "start":
            fixed = world.goal.to_dict() if world.goal is not None else goal
        else:
            fixed = world.start.to_dict() if world.start is not None else start
        n = int(self.cells.value)
        scale = world.arena.height / world.arena.width
        grid = GridSpec(nx=n, ny=max(2, round(n * scale)), headings=int(self.headings.value))
        return Request(
            kind=kind,
            policy=policy,
            world=world,
            fixed=tuple(sorted(fixed.items())),
            env_kwargs=tuple(sorted(self._player.env_kwargs.items())),
            grid=grid,
        )

    def _layout(self) -> World:
        """The edited world; for a procedural one (a fresh layout every episode) the layout
        on screen, kept fixed, so every cell's episode runs in the same obstacles."""
        world = self._doc.world
        if not world.procedural:
            return world
        shown = self._player.env.unwrapped.world
        if self._frozen is None or self._frozen[0] is not shown:
            self._frozen = (shown, dataclasses.replace(shown, procedural=False))
        return self._frozen[1]

    def refresh(self) -> None:
        """Recompute when anything the map depends on changed (the app calls this at its poll
        rate too, which catches a new policy or a new episode's goal)."""
        with self._lock:
            self._refresh()

    def _refresh(self) -> None:
        request = self.request()
        set_if_changed(self.headings, "disabled", MODES[self.mode.value] != "start")
        if request is None:
            if self._requested is not None or self.map is not None:
                self._requested = None
                self._worker.cancel()
                self._show(None)
            off = MODES[self.mode.value] is None
            set_if_changed(
                self.status_md,
                "content",
                "Off: choose a map to see where the policy fails."
                if off
                else "No policy is driving: load one to map it.",
            )
            return
        if request.same_as(self._requested):
            return
        self._requested = request
        if self.map is None:
            self.status_md.content = "Computing…"
        elif not self.status_md.content.endswith("updating…"):
            self.status_md.content += " · updating…"
        self._worker.submit(request)

    poll = refresh

    def _compute(self, request: Request, cancel: Callable[[], bool]) -> StressMap | None:
        run = stress_map if request.kind == "start" else goal_map
        return run(
            request.policy,
            request.world,
            dict(request.fixed),
            dict(request.env_kwargs),
            request.grid,
            cancel=cancel,
        )

    def _arrived(self, request: Request, m: StressMap) -> None:
        if not request.same_as(self._requested):
            return  # settings changed while it ran: the newer request is on its way
        self.map = m
        self._show(m)
        self.status_md.content = summary(m)
        self.computed_at = time.monotonic()
        self.maps_drawn += 1

    def _failed(self, request: Request, err: Exception) -> None:
        log.info("stress map: %s", err)
        if request.same_as(self._requested):
            self._show(None)
            self.status_md.content = f"Not computed: {err}"

    # --- the floor image -------------------------------------------------------------------

    def _show(self, m: StressMap | None) -> None:
        if m is None:
            self.map = None
            self.legend_md.visible = False
            if self._image is not None:
                self._image.visible = False
            return
        self.legend_md.visible = True
        w = float(m.xs[-1] - m.xs[0]) * len(m.xs) / (len(m.xs) - 1)
        h = float(m.ys[-1] - m.ys[0]) * len(m.ys) / (len(m.ys) - 1)
        image = paint(m)
        with self._server.atomic():
            if self._image is not None:
                self._image.remove()
            self._image = self._server.scene.add_image(
                "/stress/map",
                image,
                render_width=w,
                render_height=h,
                format="png",
                position=(0.0, 0.0, FLOOR_Z),
                cast_shadow=False,
                receive_shadow=False,
            )
        self._image.on_click(guarded(self._server, "Stress map")(self._on_click))

    def _on_click(self, event: viser.SceneNodePointerEvent) -> None:
        if self._busy() or self.map is None:
            return
        hit = floor_point(np.asarray(event.ray_origin), np.asarray(event.ray_direction))
        if hit is not None:
            self.replay_at(*hit, client=event.client)

    def replay_at(self, x: float, y: float, client: viser.ClientHandle | None = None) -> bool:
        """Replay the episode of the cell (and heading wedge) under floor point (x, y); False
        where there is none (outside the grid, or a cell where the robot does not fit)."""
        m = self.map
        cell = m.cell_at(x, y) if m is not None else None
        if m is None or cell is None:
            return False
        ix, iy = cell
        h = m.outcome.shape[2]
        k = int(wedge_index(np.array(x - m.xs[ix]), np.array(y - m.ys[iy]), h))
        if m.outcome[iy, ix, k] == BLOCKED:
            notify(
                self._server,
                "Stress map",
                f"No episode at ({m.xs[ix]:.2f}, {m.ys[iy]:.2f}): the robot does not fit there.",
                client=client,
            )
            return False
        start, goal = m.episode(ix, iy, k)
        self._player.replay(start, goal, m.actions(ix, iy, k))
        return True

    def close(self) -> None:
        """Stop the background worker."""
        self._worker.close()
