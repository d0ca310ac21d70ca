"""The "Playback" folder: play / pause / step / reset, speed, rays, the view, the counters.

Thin: each control calls the `Player`. Keyboard shortcuts (viser commands, also in its command
palette; not while typing in a field): space plays or pauses, ``S`` steps, ``R`` starts a new
episode, ``T`` shows the arena from above. "View" turns every tab's camera to the top-down
plan of the arena or back to the angled view the lab opens with (lab/ui/camera.py). The
counters (goal / collision / timeout since the last reset) are refreshed by `poll`, which the
app calls a few times per second, with the frame rate the slowest open tab really draws at
(acknowledged frames, lab/ui/pacing.py), not the rate the server computes frames at, which
hides a page that cannot keep up.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from lab.ui.camera import ANGLED, look, look_from_above
from lab.ui.notify import guarded
from lab.ui.playback import SPEEDS, Player
from lab.ui.scene import SceneView


class PlaybackPanel:
    """Transport controls for the `Player` and the outcome counters."""

    def __init__(
        self,
        server: viser.ViserServer,
        player: Player,
        view: SceneView,
        drawn_rate: Callable[[], float] = lambda: 0.0,
        arena: Callable[[], tuple[float, float]] = lambda: (4.0, 4.0),
    ) -> None:
        """``drawn_rate``: frames per second the slowest tab really draws (lab/ui/pacing.py);
        ``arena``: the edited world's width and height (m), for the top-down view."""
        self._server = server
        self._arena = arena
        self._player = player
        self._drawn_rate = drawn_rate
        self._view = view
        gui = server.gui
        with gui.add_folder("Playback"):
            self.transport = gui.add_button_group("Play", ("Play", "Pause", "Step", "Reset"))
            self.speed = gui.add_slider("Speed (×)", SPEEDS[0], SPEEDS[1], 0.5, 1.0)
            self.rays = gui.add_checkbox("Show LiDAR rays", True)
            self.camera = gui.add_button_group("View", ("Top-down", "Angled"))
            self.counts_md = gui.add_markdown("")
            self.reset_counts = gui.add_button("Reset counters")
        self.transport.on_click(guarded(server, "Playback")(self._on_transport))
        self.speed.on_update(guarded(server, "Speed")(self._on_speed))
        self.rays.on_update(lambda _: view.set_rays_visible(bool(self.rays.value)))
        self.reset_counts.on_click(lambda _: (player.reset_counts(), self.poll()))
        self.camera.on_click(guarded(server, "View")(self._on_camera))
        self.shortcuts = {
            "space": gui.add_command("Play / pause", hotkey="space", icon=viser.Icon.PLAYER_PLAY),
            "S": gui.add_command("Step once", hotkey="S", icon=viser.Icon.PLAYER_TRACK_NEXT),
            "R": gui.add_command("New episode", hotkey="R", icon=viser.Icon.REFRESH),
            "T": gui.add_command("Top-down view", hotkey="T", icon=viser.Icon.MAP),
        }
        actions = {
            "space": lambda _: self._transport("Pause" if player.playing else "Play"),
            "S": lambda _: self._transport("Step"),
            "R": lambda _: self._transport("Reset"),
            "T": lambda event: self._look(event.client, "Top-down"),
        }
        for key, command in self.shortcuts.items():
            command.on_trigger(guarded(server, "Shortcut")(actions[key]))
        self.poll()

    def _on_transport(self, _: Any) -> None:
        self._transport(self.transport.value)

    def _transport(self, action: str) -> None:
        if action == "Play":
            self._player.play()
        elif action == "Pause":
            self._player.pause()
        elif action == "Step":
            self._player.pause()
            self._player.step_once()
        else:
            self._player.reset_episode()
        self.poll()  # show the new state now, not at the next poll

    def _on_camera(self, _: Any) -> None:
        for client in self._server.get_clients().values():  # every tab shows one lab
            self._look(client, self.camera.value)

    def _look(self, client: viser.ClientHandle | None, view: str) -> None:
        if client is None:
            return
        if view == "Top-down":
            look_from_above(client, *self._arena())
        else:
            look(client, ANGLED)

    def _on_speed(self, _: Any) -> None:
        speed = float(self.speed.value)
        if not SPEEDS[0] <= speed <= SPEEDS[1]:
            raise ValueError(f"Speed: must be in {SPEEDS[0]:g}..{SPEEDS[1]:g}, got {speed:g}")
        self._player.set_speed(speed)

    def poll(self) -> None:
        """Refresh the counters line."""
        c = self._player.counts
        state = "playing" if self._player.playing else "paused"
        self.counts_md.content = (
            f"goal **{c['goal']}** · collision **{c['collision']}** · timeout **{c['timeout']}**"
            f"  \n{state} at {self._player.speed:g}× · episode step {self._player.step}"
            f" · drawn {self._drawn_rate():.0f} fps"
        )
