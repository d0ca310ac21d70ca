"""The training panel: a run's settings, start / pause / resume / stop, progress, the runs list.

Training never runs in the UI process: Start turns the form and the world in the editor into an
``ExperimentConfig`` (the world goes in inline, so the run's config.toml holds exactly what was
on screen) and hands it to lab.server's ``JobManager``, which spawns a worker process. The panel
only polls ``JobManager.progress`` a few times per second (`poll`, driven by the app), so a
click stays quick however hard the worker trains. A bad value comes back from the config's
validation as a ``ConfigError`` naming the dotted key and its range, and is shown as a
notification; a crashed worker's error is shown the same way, once.

Pause and Stop act on the selected run's live worker. Resume un-pauses it; for a run with no
live worker — stopped, interrupted (its process was killed), failed, or trained in an earlier
session and chosen in the runs list — it continues the run from its latest checkpoint in a new
worker (``JobManager.resume_run``).

"Seeds" (1 to ``MAX_SEEDS``) above 1 starts a group of seeds (Seed, Seed+1, ...) as one
batched learner in one worker (``JobManager.start_batched_group``; an algorithm without a
batched group, which no shipped one is, in parallel workers: ``start_group``);
``on_group(run_ids)`` then lets the app overlay every seed and the group's mean and band on
the plots.

The runs dropdown lists every run under the runs folder plus ``SHIPPED``, the policy the lab
opens with; choosing one calls ``on_select(run_id | None)`` (the curves and the checkpoint
slider follow it).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from lab.algos import ALGORITHMS, BATCHED_ALGORITHMS
from lab.server import (
    RESUMABLE_STATUSES,
    ExperimentConfig,
    Job,
    JobManager,
    Run,
    RunStatus,
    list_runs,
)
from lab.server.checkpoint import checkpoint_config
from lab.server.recipes import (
    ALGOS,
    DEFAULT_ALGO,
    benchmark_entry,
    expected_time,
    recipe_dict,
    warm_start_algo,
)
from lab.server.warm_start import with_source_settings
from lab.sim import REWARD_PRESETS, REWARD_TERMS
from lab.ui.notify import guarded, notify
from lab.ui.world_doc import WorldDoc

log = logging.getLogger(__name__)

SHIPPED = "shipped policy"
MAX_SEEDS = 8  # seeds one Start trains together
CHECKPOINTS_PER_RUN = 10  # checkpoints (and evaluations) a run from the form writes
START_FROM = ("scratch", "shipped policy", "selected checkpoint")


class TrainingPanel:
    """The "Train" folder of the control panel."""

    def __init__(
        self,
        server: viser.ViserServer,
        jobs: JobManager,
        doc: WorldDoc,
        runs_dir: Path,
        on_select: Callable[[str | None], None],
        checkpoints: Callable[[], dict[str, Path | None]] = dict,
        on_group: Callable[[list[str]], None] = lambda ids: None,
    ) -> None:
        self._server = server
        self._jobs = jobs
        self._doc = doc
        self._runs_dir = runs_dir
        self._on_select = on_select
        self._checkpoints = checkpoints  # "shipped policy" / "selected checkpoint" -> its file
        self._on_group = on_group  # the run ids of a group of seeds just started
        self._reported: set[str] = set()
        self._syncing = False
        self._build_gui()

    def _build_gui(self) -> None:
        gui, server = self._server.gui, self._server
        with gui.add_folder("Train"):
            self.algo = gui.add_dropdown("Algorithm", ALGOS, initial_value=DEFAULT_ALGO)
            self.expected_md = gui.add_markdown("")
            self.reward = gui.add_dropdown("Reward", tuple(REWARD_PRESETS), initial_value="default")
            with gui.add_folder("Reward weights", expand_by_default=False):
                self.weights = {
                    term: gui.add_slider(term, -200.0, 200.0, 0.01, 0.0, hint=text)
                    for term, text in REWARD_TERMS.items()
                }
            self.lr = gui.add_number("Learning rate", 3e-4, step=1e-5)
            self.batch = gui.add_number("Batch size", 256, step=1)
            self.total_steps = gui.add_number("Total steps", 20_000, step=1000)
            self.num_envs = gui.add_number("Parallel envs", 4, step=1)
            self.seed = gui.add_number("Seed", 0, step=1)
            self.seeds = gui.add_number(
                "Seeds", 1, min=1, max=MAX_SEEDS, step=1,
                hint="Train this many seeds (Seed, Seed+1, ...) together in one batched "
                "learner. The plots show each seed and their mean with a 95 % band.",
            )  # fmt: skip
            self.stop_at = gui.add_number(
                "Stop at success", 0.95, min=0.0, max=1.0, step=0.05,
                hint="End the run at the first evaluation with this success rate (0: train "
                "the whole budget).",
            )  # fmt: skip
            self.start_from = gui.add_dropdown(
                "Start from", START_FROM, initial_value="scratch",
                hint="Scratch, or the weights of the shipped policy or of the checkpoint on "
                "the Play tab (the run takes that policy's algorithm and network).",
            )  # fmt: skip
            self.previous_action = gui.add_checkbox(
                "Previous action in observation",
                True,
                hint=(
                    "Append the policy's last action (v, ω) to its observation, after the "
                    "LiDAR ranges and the goal, as the thesis does. Off: it sees only ranges "
                    "and goal (two inputs fewer) and must act on what it senses now. Playback "
                    "takes the setting from each checkpoint."
                ),
            )
            self.previous_scan = gui.add_checkbox(
                "Previous scan in observation", False,
                hint="Append the LiDAR scan of the step before, so the policy can see which "
                "obstacles move and how fast (n inputs more). Playback takes the setting from "
                "each checkpoint.",
            )  # fmt: skip
            self.start_button = gui.add_button("Start", color="green", icon=viser.Icon.PLAYER_PLAY)
            self.control = gui.add_button_group("Run", ("Pause", "Resume", "Stop"))
            self.progress = gui.add_progress_bar(0.0, animated=False)
            self.status_md = gui.add_markdown("No run yet.")
            self.runs = gui.add_dropdown("Runs", (SHIPPED,), initial_value=SHIPPED)
        self._apply_preset()
        self._apply_algo_defaults()
        self.reward.on_update(lambda _: self._apply_preset())
        self.algo.on_update(lambda _: self._apply_algo_defaults())
        self.start_from.on_update(guarded(server, "Start from")(self._on_start_from))
        self.start_button.on_click(guarded(server, "Start training")(self._on_start))
        self.control.on_click(guarded(server, "Run control")(self._on_control))
        self.runs.on_update(guarded(server, "Runs")(self._on_run_chosen))
        self.refresh_runs()

    # --- form ------------------------------------------------------------------------------

    def _apply_preset(self) -> None:
        weights = REWARD_PRESETS[self.reward.value]
        for term, slider in self.weights.items():
            slider.value = float(weights.get(term, 0.0))

    def _apply_algo_defaults(self) -> None:
        """Fill the form with the chosen algorithm's recipe (lab.server.recipes), its warm
        start recipe when the run starts from a policy."""
        algo = self.algo.value
        table = recipe_dict(algo)
        warm = self.start_from.value != "scratch"
        hparams = {
            **ALGORITHMS[algo].defaults,
            **(warm_start_algo(algo) if warm else table["algo"]),
        }
        self.lr.value = float(hparams["learning_rate"])
        self.batch.value = int(hparams["batch_size"])
        train = table["train"]
        self.total_steps.value = int(train["total_steps"])
        self.num_envs.value = int(train["num_envs"])
        self.stop_at.value = float(train.get("stop_at_success", 0.0))
        self.expected_md.content = expected_text(algo)

    def build_config(self) -> ExperimentConfig:
        """The experiment the form and the edited world describe (raises ConfigError): the
        chosen algorithm's recipe with the form's values on top. Starting from a policy takes
        that policy's algorithm, network and observation settings, which its weights need."""
        data = recipe_dict(self.algo.value)
        source = self._source()
        if source is not None:
            data = with_source_settings(data, checkpoint_config(source))
        else:
            env = data.setdefault("env", {})
            env["previous_action"] = bool(self.previous_action.value)
            env["previous_scan"] = bool(self.previous_scan.value)
        algo = data["algo"]["name"]
        hparams = dict(data["algo"])
        hparams["learning_rate"] = float(self.lr.value)
        hparams["batch_size"] = int(self.batch.value)
        total = int(self.total_steps.value)
        train = data["train"]
        every = max(1, total // CHECKPOINTS_PER_RUN)  # the slider's points, whatever the budget
        train.update(total_steps=total, num_envs=int(self.num_envs.value),
                     seed=int(self.seed.value), checkpoint_every=every, eval_every=every,
                     log_every=max(1, min(1000, every // 2)))  # fmt: skip
        stop_at = float(self.stop_at.value)
        train.pop("stop_at_success", None)
        if stop_at > 0:
            train["stop_at_success"] = stop_at
        if source is not None:
            train["init_from"] = str(source)
        preset = REWARD_PRESETS[self.reward.value]
        weights = {
            t: float(s.value) for t, s in self.weights.items() if s.value != preset.get(t, 0.0)
        }
        return ExperimentConfig.from_dict(
            {
                **data,
                "name": f"{algo}-{self._doc.world.name}",
                "world": {"inline": self._doc.data},
                "reward": {"preset": self.reward.value, "weights": weights},
                "algo": hparams,
                "train": train,
            }
        )

    def _on_start_from(self, _: Any) -> None:
        """A policy's weights need its algorithm: the form switches to it (and its warm-start
        recipe)."""
        source = self._source()
        algo = checkpoint_config(source).algo.name if source is not None else self.algo.value
        if algo != self.algo.value:
            self.algo.value = algo  # its on_update fills the form (the warm-start recipe)
        else:
            self._apply_algo_defaults()  # the warm-start recipe, or back to the recipe

    def _source(self) -> Path | None:
        """The checkpoint "Start from" names (None: scratch); ValueError if there is none."""
        choice = self.start_from.value
        if choice == "scratch":
            return None
        path = self._checkpoints().get(choice)
        if path is None:
            raise ValueError(f"Start from: no {choice} is loaded on the Play tab")
        return path

    # --- buttons ---------------------------------------------------------------------------

    def _on_start(self, event: Any) -> None:
        seeds = self.seed_count()
        cfg = self.build_config()
        if seeds == 1:
            job = self._jobs.start(cfg)
            notify(self._server, "Training started", f"run {job.id}", client=event.client,
                   seconds=3)  # fmt: skip
            self.refresh_runs()
            self.runs.value = job.id  # fires _on_run_chosen
            return
        batched = cfg.algo.name in BATCHED_ALGORITHMS
        start = self._jobs.start_batched_group if batched else self._jobs.start_group
        jobs = start(cfg, seeds)
        how = "in one batched learner" if batched else "in parallel workers"
        notify(self._server, "Training started", f"{seeds} seeds of {jobs[0].run.group} {how}",
               client=event.client, seconds=3)  # fmt: skip
        self.refresh_runs()
        self.runs.value = jobs[0].id  # fires _on_run_chosen
        self._on_group([j.id for j in jobs])

    def seed_count(self) -> int:
        """The "Seeds" field, checked: a whole number from 1 to MAX_SEEDS."""
        value = self.seeds.value
        if value != int(value) or not 1 <= value <= MAX_SEEDS:
            raise ValueError(f"Seeds: must be a whole number from 1 to {MAX_SEEDS}, got {value}")
        return int(value)

    def _on_control(self, event: Any) -> None:
        action = self.control.value
        if action == "Resume":
            self._resume(event)
        else:
            job = self.selected_job()
            if job is None or not job.alive:
                raise ValueError(f"{action}: select a run that is training now")
            if action == "Pause":
                self._jobs.pause(job.id)
            else:
                self._jobs.stop(job.id)
        self.poll()

    def _resume(self, event: Any) -> None:
        """Un-pause the selected run's worker; a run with no live worker (stopped, interrupted,
        crashed, or from an earlier session) continues from its latest checkpoint in a new one."""
        job = self.selected_job()
        if job is not None and job.alive:
            if job.status == RunStatus.STOPPING:
                raise ValueError(f"Resume: run {job.id} is stopping; resume it once it stopped")
            self._jobs.resume(job.id)
            return
        run_id = self.selected_run_id
        if run_id is None:
            raise ValueError("Resume: select a run (the shipped policy does not train)")
        run = Run(self._runs_dir / run_id)
        status = run.status().get("status")
        if status not in RESUMABLE_STATUSES:
            *most, last = RESUMABLE_STATUSES
            allowed = f"{', '.join(most)} or {last}"
            raise ValueError(f"Resume: run {run_id} is {status}; only a {allowed} run continues")
        self._reported.discard(run_id)  # a new worker: report it if it fails too
        job = self._jobs.resume_run(run)
        notify(self._server, "Training resumed", f"run {job.id}", client=event.client, seconds=3)

    def _on_run_chosen(self, _: Any) -> None:
        if not self._syncing:
            run_id = None if self.runs.value == SHIPPED else self.runs.value
            self._on_select(run_id)
            self.poll()

    # --- polled by the app -----------------------------------------------------------------

    @property
    def selected_run_id(self) -> str | None:
        """The run the panels show (None: the shipped policy)."""
        return None if self.runs.value == SHIPPED else self.runs.value

    def selected_job(self) -> Job | None:
        """The JobManager's job for the selected run, if it was started in this session."""
        run_id = self.selected_run_id
        return next((j for j in self._jobs.jobs() if j.id == run_id), None)

    def refresh_runs(self) -> None:
        """Re-read the runs folder into the dropdown (keeps the selection)."""
        ids = [r.id for r in list_runs(self._runs_dir)] if self._runs_dir.is_dir() else []
        for job in self._jobs.jobs():
            if job.id not in ids:
                ids.append(job.id)
        options = (SHIPPED, *ids)
        if tuple(self.runs.options) != options:
            self._syncing = True
            try:
                self.runs.options = options
            finally:
                self._syncing = False

    def poll(self) -> None:
        """Refresh progress and status from the JobManager; report crashed workers once."""
        for job in self._jobs.jobs():
            self._jobs.progress(job.id)
            if (
                job.status in (RunStatus.FAILED, RunStatus.DIVERGED)
                and job.id not in self._reported
            ):
                self._reported.add(job.id)
                reason = (job.error or job.status).strip().splitlines()[-1]
                notify(self._server, f"Run {job.id} {job.status}", reason, error=True, seconds=15)
        job = self.selected_job()
        if job is None:
            self.progress.value = 0.0
            self.status_md.content = (
                "Showing the shipped policy."
                if self.selected_run_id is None
                else f"Run **{self.selected_run_id}** (on disk; not training in this session)."
            )
            return
        p = job.progress
        if p is None:
            self.status_md.content = f"**{job.id}**: {job.status}"
            return
        total = max(int(p.total_steps), 1)
        self.progress.value = float(min(100.0, 100.0 * p.step / total))
        self.progress.animated = job.status == RunStatus.RUNNING
        ret = "–" if p.mean_return is None else f"{p.mean_return:.1f}"
        # A rate and an ETA only while it trains: a paused worker's rate decays towards 0
        # and its ETA grows to hours, which says nothing about the run.
        pace = ""
        if job.status == RunStatus.RUNNING and p.status != RunStatus.PAUSED:
            eta = "–" if p.eta_s is None else _clock(p.eta_s)
            pace = f" · {p.steps_per_s:,.0f} steps/s · ETA {eta}"
        self.status_md.content = (
            f"**{job.id}**: {job.status} · step {p.step:,} / {total:,}{pace} · return {ret}"
        )


def expected_text(algo: str) -> str:
    """What the committed `lab bench learn` run says this recipe takes on `cluttered`."""
    if benchmark_entry(algo) is None:
        return "Recipe: not benchmarked yet (`lab bench learn --learners lab-" + algo + "`)."
    t90, t80 = expected_time(algo, 0.90), expected_time(algo, 0.80)
    if t90 is not None:
        return (
            f"Recipe: about **{t90:.0f} s** of training to 90 % success on `cluttered` (2 cores)."
        )
    if t80 is not None:
        return (
            f"Recipe: about **{t80:.0f} s** of training to 80 % success on `cluttered`; most "
            "seeds did not reach 90 % within the benchmark's budget (2 cores)."
        )
    return "Recipe: most seeds reached neither 80 % nor 90 % on `cluttered` within the benchmark."


def _clock(seconds: float) -> str:
    seconds = int(max(0.0, seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"
