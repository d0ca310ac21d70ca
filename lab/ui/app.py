"""The Mapless Lab browser app: wires the scene, the editor, the panels and playback together.

`LabApp` builds everything on one ``viser.ViserServer``; `serve` is what ``lab serve`` runs.

Flows (../shared/ARCHITECTURE.md): the editor changes one `WorldDoc`; every change redraws the
scene and goes into the playing env between two steps. Playback (`Player`) runs in its own
thread in this process and renders each frame in one ``server.atomic()`` batch, paced by what
the open tabs acknowledge (lab/ui/pacing.py: a frame of mere motion is skipped while a tab
has not drawn the last one); the editor asks
it which robot drives (its radius), so a dragged start or goal keeps exactly that robot inside
the walls, and the world asks it before every edit whether that robot still fits at a fixed
start and goal (an edit that leaves it no room is refused, as is a checkpoint whose robot does
not fit: lab/ui/playback.py). Training runs only in worker processes started by lab.server's
``JobManager``; a poller thread here reads progress, metric rows and new checkpoints a few
times per second (``POLL_HZ``), never per training step. The Stress tab's stress map and
trajectory fan and the inspector's charts compute in background threads of their own
(lab.server's ``LatestOnly``: debounced, the newest request wins), so playback stays smooth.

**Several tabs.** viser's scene and GUI are global, and the lab keeps it that way: every tab
shows the same world, the same selection and gizmo, the same robot and the same panels; an edit,
a button or a slider in one tab shows in all of them at once (they are views of one lab, like
several screens on one machine). Notifications are the exception: an error goes only to the tab
whose action caused it; news that concerns everyone (a crashed worker, a missing shipped policy)
goes to all tabs.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from lab.server import JobManager, Run, list_runs
from lab.server import shipped_policy as shipped_policy_named
from lab.sim import World
from lab.ui.access import lab_server, make_guard
from lab.ui.camera import ANGLED
from lab.ui.checkpoints import CheckpointPanel
from lab.ui.editor import Editor
from lab.ui.fan_panel import FanPanel
from lab.ui.inspector import InspectorPanel
from lab.ui.pacing import FramePacer
from lab.ui.playback import Frame, Player
from lab.ui.playback_panel import PlaybackPanel
from lab.ui.plots import Curves
from lab.ui.scene import SceneView
from lab.ui.stress_panel import StressPanel
from lab.ui.training_panel import TrainingPanel
from lab.ui.world_doc import WorldDoc

log = logging.getLogger(__name__)

POLL_HZ = 4.0
RUNS_REFRESH_S = 2.0
OUTCOME_TEXT = {"goal": "GOAL reached", "collision": "COLLISION", "timeout": "TIMEOUT"}


class LabApp:
    """The whole lab on one viser server (build it, `start` it, `close` it)."""

    def __init__(
        self,
        server: viser.ViserServer,
        world: World,
        runs_dir: Path | str = "runs",
        shipped_policy: Path | None = None,
        jobs: JobManager | None = None,
        worlds_dir: Path | str | None = None,
    ) -> None:
        """``shipped_policy``: the file that drives when no run is shown (default: the
        package's default shipped policy, ``lab.server.shipped_policy("default")``);
        ``worlds_dir``: where the editor saves and loads world files (default: ``worlds/``
        next to the runs folder)."""
        if shipped_policy is None:
            shipped_policy = shipped_policy_named("default").path
        self.server = server
        self.runs_dir = Path(runs_dir)
        server.gui.configure_theme(show_share_button=False, brand_color=(30, 90, 230))
        server.gui.set_panel_label("Mapless Lab")
        server.initial_camera.position = ANGLED["position"]
        server.initial_camera.look_at = ANGLED["look_at"]
        server.initial_camera.up = (0.0, 0.0, 1.0)

        self.pacer = FramePacer(server)
        self.player = Player(world, render=self._render)
        self.doc = WorldDoc(world, check=self.player.check_world)
        self.view = SceneView(server.scene, on_pick=self._on_pick)
        self.view.draw_world(self.doc.data)
        self.jobs = jobs if jobs is not None else JobManager(runs_dir=self.runs_dir)
        tabs = server.gui.add_tab_group()
        with tabs.add_tab("Play", viser.Icon.ROBOT):
            self.policy = CheckpointPanel(server, self.player, self.doc, shipped_policy)
            self.playback = PlaybackPanel(
                server,
                self.player,
                self.view,
                drawn_rate=lambda: self.pacer.rate,
                arena=lambda: (self.doc.world.arena.width, self.doc.world.arena.height),
            )
            self.inspector = InspectorPanel(server, self.player)
        with tabs.add_tab("Edit", viser.Icon.EDIT):
            self.editor = Editor(
                server,
                self.doc,
                self.view,
                worlds_dir=Path(worlds_dir) if worlds_dir else self.runs_dir.parent / "worlds",
                robot_radius=lambda: self.player.robot_radius,
            )
        with tabs.add_tab("Stress", viser.Icon.MAP):
            self.stress = StressPanel(
                server, self.player, self.doc, busy=lambda: self.editor.armed is not None
            )
            self.fan = FanPanel(server, self.player, self.doc, checkpoint=lambda: self.policy.path)
        with tabs.add_tab("Train", viser.Icon.BARBELL):
            self.training = TrainingPanel(
                server, self.jobs, self.doc, self.runs_dir, on_select=self.select_run,
                on_group=self.compare_group,
                checkpoints=lambda: {
                    "shipped policy": self.policy.shipped,
                    "selected checkpoint": self.policy.path,
                },
            )  # fmt: skip
            self.curves = Curves(server)
        self.doc.subscribe(self._on_world)
        self._stop = threading.Event()
        self._poller: threading.Thread | None = None
        self._runs: dict[str, Run] = {}
        self.refresh_runs()
        self.policy.show(None)
        server.on_client_connect(self._greet)

    # --- lifecycle -------------------------------------------------------------------------

    def start(self, play: bool = True) -> None:
        """Start playback (playing, unless ``play`` is False) and the poller thread."""
        self.player.start()
        if play:
            self.player.play()
        self._poller = threading.Thread(target=self._poll_loop, name="lab-poller", daemon=True)
        self._poller.start()

    def close(self) -> None:
        """Stop the poller and playback, and stop every training worker."""
        self._stop.set()
        if self._poller is not None:
            self._poller.join(timeout=5.0)
        self.stress.close()
        self.fan.close()
        self.inspector.close()
        self.player.close()
        self.pacer.close()
        self.jobs.shutdown()

    # --- wiring ----------------------------------------------------------------------------

    def _greet(self, client: viser.ClientHandle) -> None:
        """Tell a newly opened tab what it is looking at when no policy is driving."""
        if self.player.policy is None:
            client.add_notification(
                "No policy driving", self.policy.driving_md.content, auto_close_seconds=10
            )

    def _on_pick(self, key: str) -> None:
        self.editor.pick(key)

    def _on_world(self, world: World, data: dict[str, Any]) -> None:
        with self.server.atomic():
            self.view.draw_world(data)
        self.player.set_world(world)

    def select_run(self, run_id: str | None) -> None:
        """Show run ``run_id`` in the curves and the checkpoint slider (None: shipped policy)."""
        self.refresh_runs()
        run = self._runs.get(run_id) if run_id is not None else None
        if run_id is not None and run is None:
            raise ValueError(f"Runs: no run {run_id!r} under {self.runs_dir}")
        self.curves.show(run)
        self.policy.show(run)

    def compare_group(self, run_ids: list[str]) -> None:
        """Overlay a group of seeds just started on the plots (each seed, mean and band)."""
        self.refresh_runs()
        self.curves.compare_group(run_ids)

    def refresh_runs(self) -> None:
        """Re-read the runs folder (runs list, comparison list)."""
        runs = list_runs(self.runs_dir) if self.runs_dir.is_dir() else []
        self._runs = {r.id: r for r in runs}
        self.training.refresh_runs()
        self.curves.set_runs(self._runs)

    def _render(self, frame: Frame) -> None:
        view = self.view
        x, y, _ = frame.pose
        plain = not (frame.forced or frame.new_episode or frame.world or frame.outcome)
        if plain and not self.pacer.ready():  # a tab has not drawn the last frame yet
            view.trail_add(x, y, send=False)
            return
        with self.server.atomic():
            if frame.world is not None:
                view.draw_world(frame.world)
            if frame.new_episode:
                view.show_outcome(None)
                view.trail_reset((x, y))
                view.set_start(frame.start)
                view.set_goal(frame.goal, frame.goal_radius)
            if frame.obstacle_poses is not None:
                for i, pose in enumerate(frame.obstacle_poses):
                    view.move_obstacle(i, *pose)
            view.draw_robot(
                frame.pose,
                frame.radius,
                frame.ranges,
                frame.beam_angles,
                frame.range_limits,
                frame.scan_pose,
            )
            view.trail_add(x, y)
            if frame.outcome is not None:
                view.show_outcome(OUTCOME_TEXT.get(frame.outcome, frame.outcome), at=(x, y))
        self.pacer.sent()

    def _poll_loop(self) -> None:
        last_refresh = 0.0
        while not self._stop.wait(1.0 / POLL_HZ):
            try:
                if time.monotonic() - last_refresh > RUNS_REFRESH_S:
                    last_refresh = time.monotonic()
                    self.refresh_runs()
                self.poll()
            except Exception:  # keep polling: one bad read must not freeze the panels
                log.exception("poll failed")

    def poll(self) -> None:
        """One round of panel refreshes (the poller calls this at POLL_HZ)."""
        self.training.poll()
        self.curves.poll()
        self.policy.poll()
        self.playback.poll()
        self.stress.poll()
        self.inspector.poll()
        self.fan.poll()


def serve(
    host: str = "127.0.0.1",
    port: int = 8080,
    world: str = "cluttered",
    runs_dir: str | Path = "runs",
    announce: Callable[[str], None] | None = None,
    token: str | None = None,
) -> None:
    """Run the lab until Ctrl-C (or SIGTERM), then stop playback and every worker cleanly.

    The default shipped policy is resolved before anything starts: a lab without it (an
    install that lost its package data) fails here, saying what is missing and how to get
    it, instead of opening with nothing driving. Off loopback it needs a token (``token``,
    else a random one; lab/ui/access.py): the announced URL carries it, and a warning says
    who can reach the lab."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port: must be an integer in 0..65535 (0: any free port), got {port}")
    start_world = World.resolve(world)
    shipped = shipped_policy_named("default").path
    guard = make_guard(host, token)
    server = lab_server(host, port, guard, label="Mapless Lab", verbose=False)
    app = LabApp(server, start_world, runs_dir=runs_dir, shipped_policy=shipped)
    app.start()
    url = f"http://{host}:{server.get_port()}"
    if guard.token is not None:
        url += f"/?token={guard.token}"
    if not guard.loopback:
        log.warning(
            "Mapless Lab listens on %s, beyond this machine: whoever has the token can train, "
            "write under %s and worlds/ (use --host 127.0.0.1 to keep it local)",
            host,
            runs_dir,
        )
    log.info("Mapless Lab at %s", url)
    if announce is not None:
        announce(url)
    # SIGINT too: a process started in the background of a script inherits SIGINT ignored,
    # and Python then leaves it so; the lab must still stop on Ctrl-C sent to its group
    previous = {
        signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_interrupt),
        signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
    }
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        log.info("stopping the lab")
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        app.close()
        server.stop()


def _raise_interrupt(signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt
