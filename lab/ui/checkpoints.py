"""Which policy drives: the checkpoint slider, latest / best, follow latest, evaluate here.

The "Checkpoint" slider (lab/ui/checkpoint_slider.py) runs over the selected run's step
checkpoints, its value the training step of the one chosen, its tick marks naming some of
them ("20k", "40k") and following the run as checkpoints appear.
"Latest" and "Best" jump to the newest one and to ``best.pt``. "Follow latest" drives each new
checkpoint as it appears; choosing an older one on the slider (or "Best") unticks it, so the
user's choice is not undone by the next checkpoint. "Jump to" (Latest, Best) is hidden and
Follow latest off while a shipped policy drives (it has one file). Whatever is chosen is loaded
through lab.server (``load_policy``, weights-only, CPU) and handed to the `Player`, together
with the env settings it was trained with (``checkpoint_config(path).env_kwargs()``: robot,
LiDAR, reward), so the robot starts driving with it at once, in the world being edited. With no
run selected a shipped policy drives: the package's default one at first, or whichever the
"Shipped" dropdown names (lab.server's catalogue, `shipped_policies`: cluttered, empty, escape,
moving, random...; each one trained on the world the panel names, which the Edit tab's presets
can load; "DWA" is the classical planner, lab.sim.dwa, driven like a checkpoint); if its file
is missing the lab says so and the robot stands still (``lab serve``
refuses to start without it). The dropdown is off while a run is shown.

Loading is all or nothing. A checkpoint the player refuses — its robot does not fit at the
edited world's fixed start or goal (a waffle_pi, 0.19 m, where only the burger's 0.105 m fits),
or any other failure to rebuild the env — is not loaded: the previous policy, robot and env
keep driving, the panel (slider included) keeps naming them, and a notification says which
checkpoint was refused, which start or goal, robot and radius, and what to do (move the start,
or turn on random start/goal).

"Evaluate here" runs N episodes of the chosen checkpoint's deterministic policy in the edited
world (a background thread; lab.server's ``evaluate``) and reports the outcome rates. The
report belongs to one checkpoint: another policy driving clears it (and drops the result of an
evaluation still running for the previous one), as it zeroes the playback's outcome counters.

"Device" says where the policy's forward passes run — playback (and the stress map and fan,
which drive the player's policy) and "Evaluate here": "cpu" (the default), "auto" (CUDA when
torch sees a GPU), "cuda", or "cuda:N" for each further GPU (lab.server's ``device_choices``,
resolved by ``train_device`` as ``[train] device`` is). Changing it reloads the policy driving
on that device, the robot carrying on where it is. A device this machine lacks, or a policy that
fails to move there, changes nothing: the error names "Device" and what torch sees, the
dropdown goes back, and the policy keeps running where it ran.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any

import viser

from lab.server import (
    Run,
    checkpoint_config,
    device_choices,
    evaluate,
    is_planner_file,
    load_policy,
    shipped_policies,
    train_device,
    trained_world,
)
from lab.ui.checkpoint_slider import CheckpointSlider
from lab.ui.notify import guarded, notify
from lab.ui.playback import Player
from lab.ui.world_doc import WorldDoc

log = logging.getLogger(__name__)

MAX_EVAL_EPISODES = 1000


def shipped_choices(first: Path) -> dict[str, Path]:
    """The Shipped dropdown: name -> file, ``first`` (the file that drives when no run is
    shown) under its stem, then every other shipped policy of lab.server's catalogue."""
    others = {p.name: p.path for p in shipped_policies() if p.path != first}
    return {first.stem: first, **others}


class CheckpointPanel:
    """The "Policy" folder: choose a checkpoint, toggle stochastic, evaluate in this world."""

    def __init__(
        self, server: viser.ViserServer, player: Player, doc: WorldDoc, shipped: Path
    ) -> None:
        self._server = server
        self._player = player
        self._doc = doc
        self._shipped = shipped  # the shipped file that drives when no run is shown
        self._run: Run | None = None
        self._steps: list[tuple[int, Path]] = []
        self.path: Path | None = None  # the checkpoint driving now
        self._label = ""
        self._driving_run: Run | None = None  # the run self.path belongs to
        self.last_result: dict[str, Any] | None = None  # the last "Evaluate here" rates
        self._syncing = False
        self._device_setting = "cpu"  # the Device dropdown's accepted value
        self.device_name = "cpu"  # where the policy runs (the setting resolved)
        gui = server.gui
        folder = gui.add_folder("Policy")
        with folder:
            self.driving_md = gui.add_markdown("")
            self._choices = shipped_choices(shipped)
            names = tuple(self._choices)
            self.shipped_choice = gui.add_dropdown(
                "Shipped", names, initial_value=shipped.stem, disabled=len(names) < 2
            )
            self.checkpoint = CheckpointSlider(
                gui, folder, self._on_slider, guarded(server, "Checkpoint")
            )
            self.jump = gui.add_button_group("Jump to", ("Latest", "Best"), visible=False)
            self.follow = gui.add_checkbox("Follow latest", True, disabled=True)
            self.deterministic = gui.add_checkbox("Deterministic", True)
            self.device = gui.add_dropdown(
                "Device",
                device_choices(),
                initial_value=self._device_setting,
                hint="Where the policy runs (playback, Evaluate here): auto = CUDA if torch "
                "sees a GPU",
            )
            self.episodes = gui.add_number("Eval episodes", 20, step=1)
            self.eval_button = gui.add_button("Evaluate here", icon=viser.Icon.CHART_BAR)
            self.eval_md = gui.add_markdown("")
        self.shipped_choice.on_update(guarded(server, "Shipped")(self._on_shipped))
        self.jump.on_click(guarded(server, "Checkpoint")(self._on_jump))
        self.follow.on_update(guarded(server, "Follow latest")(self._on_follow))
        self.deterministic.on_update(guarded(server, "Deterministic")(lambda _: self._reload()))
        self.device.on_update(guarded(server, "Device")(self._on_device))
        self.eval_button.on_click(guarded(server, "Evaluate")(self._on_evaluate))
        #: Drive the newest checkpoint for the lab (a refusal is told in every tab).
        self._drive_newest = guarded(server, "Checkpoint")(
            lambda _: self._choose(len(self._steps) - 1, by_user=False)
        )

    @property
    def slider(self) -> viser.GuiSliderHandle:
        """The Checkpoint slider's handle as it is now (remade when the checkpoints change)."""
        return self.checkpoint.handle

    @property
    def shipped(self) -> Path:
        """The shipped policy file chosen in the Shipped dropdown."""
        return self._shipped

    # --- choosing --------------------------------------------------------------------------

    def show(self, run: Run | None) -> None:
        """Offer ``run``'s checkpoints (None: the shipped policy) and drive with its newest."""
        self._run = run
        self._steps = []
        self.shipped_choice.disabled = run is not None or len(self.shipped_choice.options) < 2
        no_run = run is None or run.config.is_gym
        self.jump.visible = not no_run  # (viser's button groups cannot be disabled)
        self.follow.disabled = no_run
        if run is None:
            self._set_slider_range()
            self._load_shipped(self._shipped)
            return
        if run.config.is_gym:  # its curves show; its policies act on another env's observations
            self._set_slider_range()
            still = "the robot stands still" if self.path is None else f"{self.path.name} drives"
            self.driving_md.content = (
                f"Run **{run.id}** trains `{run.config.env.id}`, a Gymnasium env: its curves "
                f"show here, its policies cannot drive in the arena ({still})."
            )
            return
        self.poll(force=True)
        if not self._steps:
            self.load(None, "none yet")

    def poll(self, force: bool = False) -> None:
        """Pick up new checkpoints of the run; with "Follow latest" drive the newest."""
        if self._run is None or self._run.config.is_gym:
            return
        steps = self._run.checkpoints()
        if steps == self._steps and not force:
            return
        grew = len(steps) > len(self._steps)
        self._steps = steps
        self._set_slider_range()
        if steps and (force or (grew and self.follow.value)):
            self._drive_newest(None)

    def _set_slider_range(self) -> None:
        driving = next((step for step, p in self._steps if p == self.path), None)
        self.checkpoint.set_steps([step for step, _ in self._steps], at=driving)

    def _on_shipped(self, _: Any) -> None:
        if self._syncing or self._run is not None:
            return
        chosen = self._choices[self.shipped_choice.value]
        try:
            self._load_shipped(chosen)
        except Exception:
            self._syncing = True  # not loaded: the dropdown names what still drives
            try:
                self.shipped_choice.value = self._shipped.stem
            finally:
                self._syncing = False
            raise
        self._shipped = chosen

    def _load_shipped(self, path: Path) -> None:
        self.load(path if path.is_file() else None, path.name)

    def _on_slider(self, index: int) -> None:
        self._choose(index, by_user=True)

    def _choose(self, index: int, by_user: bool) -> None:
        """Drive checkpoint ``index`` and show it on the slider; chosen ``by_user``, an
        older one than the newest unticks "Follow latest" (else the next one would undo it)."""
        step, path = self._steps[index]
        is_latest = index == len(self._steps) - 1
        try:
            self.load(path, f"step {step:,}" + (" (latest)" if is_latest else ""))
        except Exception:
            self._point_at_driving()  # not loaded: the slider shows what still drives
            raise
        self.checkpoint.point_at(step)
        if by_user and not is_latest and self.follow.value:
            self.follow.value = False

    def _point_at_driving(self) -> None:
        step = next((step for step, p in self._steps if p == self.path), None)
        if step is not None:
            self.checkpoint.point_at(step)

    def _on_follow(self, _: Any) -> None:
        """Ticked: drive the newest checkpoint now, not only from the next one on."""
        latest = len(self._steps) - 1
        if self.follow.value and latest >= 0 and self.path != self._steps[latest][1]:
            self._choose(latest, by_user=False)

    def _on_jump(self, _: Any) -> None:
        if self._run is None:
            raise ValueError("Jump to: select a run first (the shipped policy has one checkpoint)")
        if self.jump.value == "Latest":
            if not self._steps:
                raise ValueError(f"Jump to: run {self._run.id} has no checkpoints yet")
            self._choose(len(self._steps) - 1, by_user=False)
            return
        best = self._run.best_checkpoint()
        if best is None:
            raise ValueError(f"Jump to: run {self._run.id} has no best.pt yet (no evaluation)")
        self.load(best, "best")
        self.follow.value = False

    def _reload(self) -> None:
        if self.path is not None:
            self._drive(self.path, self._label, self._driving_run)

    def _on_device(self, _: Any) -> None:
        """Run the policy on the chosen device from now on, or change nothing (module doc)."""
        if self._syncing:
            return
        setting = self.device.value
        try:
            target = str(train_device(setting, key="Device"))  # a missing GPU: named here
            previous, self.device_name = self.device_name, target
            try:
                self._reload()
            except Exception as err:
                self.device_name = previous
                name = self.path.name if self.path is not None else "the policy"
                raise ValueError(
                    f"Device: {name} could not run on {target} ({type(err).__name__}: {err}); "
                    f"it keeps running on {previous}"
                ) from err
        except Exception:
            self._syncing = True  # the dropdown names where the policy still runs
            try:
                self.device.value = self._device_setting
            finally:
                self._syncing = False
            raise
        self._device_setting = setting

    def load(self, path: Path | None, label: str) -> None:
        """Drive with the checkpoint at ``path`` of the run shown (None: stand still) and say
        so in the panel. A checkpoint the player refuses raises a ValueError naming it and what
        keeps driving; then nothing has changed (module docstring)."""
        self._drive(path, label, self._run)

    def _drive(self, path: Path | None, label: str, run: Run | None) -> None:
        source = "shipped policy" if run is None else f"run **{run.id}**"
        if path is None:
            self._player.set_policy(None, "none")
            self._changed_to(None)
            self.path, self._label, self._driving_run = None, label, run
            if run is None:
                missing = (
                    f"`{self._shipped}` is missing (reinstall mapless-lab, or train a policy in "
                    "the Train tab); the robot stands still"
                )
                self.driving_md.content = f"No shipped policy: {missing}."
                notify(self._server, "No policy", missing, seconds=10)
            else:
                self.driving_md.content = f"{source}: no checkpoint yet; the robot waits."
            return
        config = checkpoint_config(path)
        if config.is_gym:  # its policy reads another env's observations
            raise ValueError(
                f"{path.name} not loaded: it was trained on Gymnasium env {config.env.id}, "
                "its policies cannot drive in the arena"
            )
        deterministic = bool(self.deterministic.value)
        policy = load_policy(path, deterministic=deterministic, device=self.device_name)
        env_kwargs = config.env_kwargs()
        name = f"{run.id if run else 'shipped'}:{path.name}"
        try:
            self._player.set_policy(policy, name, env_kwargs)
        except ValueError as err:  # the player changed nothing
            still = (
                "the robot stays put" if self.path is None else f"{self.path.name} keeps driving"
            )
            raise ValueError(f"{path.name} not loaded, {still}: {err}") from err
        self._changed_to(path)
        self.path, self._label, self._driving_run = path, label, run
        mode = "deterministic" if deterministic else "stochastic"
        made = "a planner tuned" if is_planner_file(path) else "trained"
        shown = label if run else f"{label} ({made} on `{trained_world(config)}`)"
        self.driving_md.content = f"Driving: {source} · {shown} · {mode} · on {self.device_name}"

    def _changed_to(self, path: Path | None) -> None:
        """Another policy drives from now on: what was said about the last one is stale."""
        if path != self.path:
            self.eval_md.content = ""
            self.last_result = None
            self._player.reset_counts()

    # --- evaluating ------------------------------------------------------------------------

    def _on_evaluate(self, event: Any) -> None:
        if self.path is None:
            raise ValueError("Evaluate here: no policy is driving (train or pick a checkpoint)")
        n = self.episodes.value
        if n != int(n) or not 1 <= n <= MAX_EVAL_EPISODES:
            raise ValueError(f"Eval episodes: must be a whole number in 1..{MAX_EVAL_EPISODES}")
        path, world, client, device = self.path, self._doc.world, event.client, self.device_name
        self.eval_md.content = f"Evaluating {int(n)} episodes on {device}…"
        threading.Thread(
            target=self._evaluate, args=(path, world, int(n), client, device), daemon=True
        ).start()

    def _evaluate(self, path: Path, world: Any, episodes: int, client: Any, device: str) -> None:
        try:
            policy = load_policy(path, device=device)
            res = evaluate(
                policy, world, episodes=episodes, seed=0, config=checkpoint_config(path)
            ).to_dict()
        except Exception as err:  # reported in the tab; the lab carries on
            log.exception("evaluation failed")
            self.eval_md.content = ""
            notify(self._server, "Evaluate", str(err), client=client, error=True)
            return
        if path != self.path:  # another policy drives now: this result is not about it
            return
        self.eval_md.content = (
            f"**{path.name}** here, {res['episodes']} episodes (deterministic, on {device}): "
            f"goal {res['success_rate']:.0%} · collision {res['collision_rate']:.0%} · "
            f"timeout {res['timeout_rate']:.0%} · SPL {res['spl']:.2f}"
        )
        self.last_result = res
