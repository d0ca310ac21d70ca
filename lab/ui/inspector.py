"""The "Episode inspector" folder: the episode on screen as charts, and its GIF download.

Charts (matplotlib, drawn to PNG images in the panel at most `CHART_HZ` times a second, only
while "Show charts" is ticked and the episode changed): v and ω over time; each reward term as
the reward counts it (weight × term) and the step reward; the return so far; and a polar plot of
the current LiDAR scan (robot frame, 0° ahead, counter-clockwise). "Download last episode (GIF)"
sends the last finished episode (lab/ui/episode_gif.py) to the tab that asked, as a real browser
download (viser's ``send_file_download``). GIF, not MP4: an MP4 encoder would need ffmpeg
(imageio-ffmpeg), which the lab does not depend on; Pillow writes GIFs.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import viser
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lab.server import LatestOnly
from lab.ui.episode_gif import render_gif
from lab.ui.episode_log import Episode, EpisodeLog
from lab.ui.notify import guarded
from lab.ui.playback import Player

log = logging.getLogger(__name__)

CHART_HZ = 1.0
DPI = 72


def _png(fig: Figure) -> np.ndarray:
    """The figure as an RGB array (what viser's image element sends as PNG)."""
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def chart_image(ep: Episode, fig: Figure | None = None) -> np.ndarray:
    """v and ω, the weighted reward terms and the return of ``ep`` over time, as RGB."""
    fig = fig or Figure(figsize=(4.4, 5.4), dpi=DPI)
    fig.clear()
    ax_v, ax_r, ax_g = fig.subplots(3, 1, sharex=True)
    t = ep.times()
    ax_v.plot(t, ep.v, color="tab:blue", lw=1.3, label="v (m/s)")
    ax_v.plot(t, ep.w, color="tab:orange", lw=1.3, label="ω (rad/s)")
    ax_v.axhline(0.0, color="0.7", lw=0.6)
    ax_v.legend(loc="upper right", fontsize=8, ncols=2)
    ax_v.set_title("commanded velocities", fontsize=9)
    for name, values in ep.terms.items():
        ax_r.plot(t, values, lw=1.0, label=name)
    ax_r.plot(t, ep.rewards, color="k", lw=0.8, ls="--", label="reward")
    ax_r.set_yscale("symlog", linthresh=1.0)  # the terminal ±100 beside shaping of ~0.1
    ax_r.legend(loc="upper left", fontsize=7, ncols=3)
    ax_r.set_title("reward terms (weight × term, symlog)", fontsize=9)
    ret = ep.returns()
    ax_g.plot(t, ret, color="tab:green", lw=1.5)
    ax_g.set_title(f"return {ret[-1]:.1f}" if len(ret) else "return", fontsize=9)
    ax_g.set_xlabel("time (s)", fontsize=8)
    for ax in (ax_v, ax_r, ax_g):
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.95, bottom=0.08, hspace=0.35)
    return _png(fig)


def scan_image(ep: Episode, fig: Figure | None = None) -> np.ndarray:
    """The latest LiDAR scan of ``ep`` as a polar plot (robot frame, 0° ahead), as RGB."""
    fig = fig or Figure(figsize=(3.2, 3.2), dpi=DPI)
    fig.clear()
    ax = fig.add_subplot(projection="polar")
    ranges = np.asarray(ep.ranges[-1], dtype=np.float64)
    angles = np.asarray(ep.beam_angles, dtype=np.float64)
    order = np.argsort(angles % (2 * np.pi))
    a, r = angles[order], ranges[order]
    ax.fill(np.append(a, a[0]), np.append(r, r[0]), color="tab:green", alpha=0.2)
    ax.scatter(a, r, c=r / ep.range_max, cmap="RdYlGn", vmin=0, vmax=1, s=10)
    ax.set_ylim(0, ep.range_max)
    ax.set_theta_zero_location("N")  # ahead is up
    ax.set_title(f"LiDAR, nearest {ranges.min():.2f} m", fontsize=9)
    ax.tick_params(labelsize=7)
    fig.subplots_adjust(left=0.08, right=0.92, top=0.86, bottom=0.06)
    return _png(fig)


def describe(ep: Episode | None) -> str:
    """One line about a finished episode."""
    if ep is None:
        return "No episode has finished yet."
    return (
        f"Last episode: **{ep.outcome}** after {ep.steps} steps ({ep.steps * ep.dt:.1f} s), "
        f"return {float(np.sum(ep.rewards)):.1f}"
    )


class InspectorPanel:
    """Charts of the episode on screen and the GIF download of the last one."""

    def __init__(self, server: viser.ViserServer, player: Player) -> None:
        self._server = server
        self.log = EpisodeLog(player)
        self._drawn_version = -1
        self._drawn_at = 0.0
        self._last_seen: Episode | None = None
        self._chart_fig = Figure(figsize=(4.4, 5.4), dpi=DPI)
        self._scan_fig = Figure(figsize=(3.2, 3.2), dpi=DPI)
        gui = server.gui
        with gui.add_folder("Episode inspector", expand_by_default=False):
            self.show = gui.add_checkbox("Show charts", False)
            self.charts = gui.add_image(np.full((8, 8, 3), 255, np.uint8), visible=False)
            self.scan = gui.add_image(np.full((8, 8, 3), 255, np.uint8), visible=False)
            self.last_md = gui.add_markdown(describe(None))
            self.download = gui.add_button(
                "Download last episode (GIF)", icon=viser.Icon.DOWNLOAD, disabled=True
            )
        self.show.on_update(lambda _: self.poll(force=True))
        self.download.on_click(guarded(server, "Download episode")(self._on_download))
        self.charts_drawn = 0
        # matplotlib takes ~0.1-0.3 s a redraw here: off the poller's thread, newest wins
        self._painter: LatestOnly[Episode, tuple[np.ndarray, np.ndarray]] = LatestOnly(
            lambda ep, cancel: (chart_image(ep, self._chart_fig), scan_image(ep, self._scan_fig)),
            self._painted,
            debounce_s=0.0,
            name="lab-inspector",
        )

    def poll(self, force: bool = False) -> None:
        """Redraw the charts when shown and the episode moved on (at most `CHART_HZ`), and
        keep the last-episode line and the Download button current."""
        last = self.log.last
        if last is not self._last_seen:
            self._last_seen = last
            self.last_md.content = describe(last)
            self.download.disabled = last is None
        shown = bool(self.show.value)
        self.charts.visible = self.scan.visible = shown
        if not shown:
            return
        ep, version = self.log.snapshot()
        due = time.monotonic() - self._drawn_at >= 1.0 / CHART_HZ
        if ep is None or ep.steps == 0 or (version == self._drawn_version and not force):
            return
        if not (due or force):
            return
        self._drawn_version, self._drawn_at = version, time.monotonic()
        self._painter.submit(ep)

    def _painted(self, ep: Episode, images: tuple[np.ndarray, np.ndarray]) -> None:
        self.charts.image, self.scan.image = images
        self.charts_drawn += 1

    def close(self) -> None:
        """Stop the chart painter."""
        self._painter.close()

    def gif(self) -> bytes:
        """The last finished episode as GIF bytes (ValueError when there is none)."""
        ep = self.log.last
        if ep is None:
            raise ValueError("Download: no episode has finished yet; play one first")
        return render_gif(ep)

    def _on_download(self, event: Any) -> None:
        data = self.gif()
        ep = self.log.last
        name = f"episode-{ep.outcome}-{ep.steps}steps.gif" if ep is not None else "episode.gif"
        target = event.client if event.client is not None else self._server
        target.send_file_download(name, data, save_immediately=True)  # a real download
