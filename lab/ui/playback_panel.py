"""The "Playback" folder: play / pause / step / reset, speed, rays, and the outcome counters.

Thin: each control calls the `Player`. The counters (goal / collision / timeout since the last
reset) are refreshed by `poll`, which the app calls a few times per second, and show the view's
frame rate the slowest open tab really draws at (acknowledged frames, lab/ui/pacing.py), not
the rate the server computes frames at, which hides a page that cannot keep up.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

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
    ) -> None:
        """``drawn_rate``: frames per second the slowest tab really draws (lab/ui/pacing.py)."""
        self._player = player
        self._drawn_rate = drawn_rate
        self._view = view
        gui = server.gui
        with gui.add_folder("Playback"):
            self.transport = gui.add_button_group("Play", ("Play", "Pause", "Step", "Reset"))
            self.speed = gui.add_slider("Speed (×)", SPEEDS[0], SPEEDS[1], 0.5, 1.0)
            self.rays = gui.add_checkbox("Show LiDAR rays", True)
            self.counts_md = gui.add_markdown("")
            self.reset_counts = gui.add_button("Reset counters")
        self.transport.on_click(guarded(server, "Playback")(self._on_transport))
        self.speed.on_update(guarded(server, "Speed")(self._on_speed))
        self.rays.on_update(lambda _: view.set_rays_visible(bool(self.rays.value)))
        self.reset_counts.on_click(lambda _: (player.reset_counts(), self.poll()))
        self.poll()

    def _on_transport(self, _: Any) -> None:
        action = self.transport.value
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
