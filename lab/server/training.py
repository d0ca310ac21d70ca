"""Training one run in this process: build envs and agent, learn with the recorder callback,
evaluate and checkpoint on schedule, resume from the latest checkpoint.

Schedule: evaluations and checkpoints happen at the first step >= each multiple of
`eval_every` / `checkpoint_every` at which the agent is checkpointable (``LoopStep``: every
step for the four algorithms, PPO included, whose state holds its partial rollout), and once
more at the end. An evaluation that sets a new best also writes a checkpoint at that step, so
`best.pt` is always a copy of some `step_<N>.pt` and a resume can restore it exactly.

Stop at success: with `train.stop_at_success`, the first evaluation whose success rate reaches
it ends the run (status "finished", reason "stop_at_success") after checkpointing that step.
Warm start: with `train.init_from`, a fresh run first takes that policy's weights
(lab.server.warm_start); a resume takes its own checkpoint's instead.

Resume: load the latest checkpoint, drop metric rows with step > its step (atomic rewrite),
rebuild the envs (the agent reseeds their resets from (seed, step)) and continue learning.
Episodes that were in progress at the checkpoint are restarted, not continued. The replay buffer
is saved only with `train.save_replay_buffer` (large files; without it a resumed off-policy
agent refills its buffer from scratch, which changes — but does not break — learning).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import torch

from lab.algos import LoopStep, make_agent
from lab.algos.devices import torch_threads
from lab.server.checkpoint import save_checkpoint
from lab.server.config import ExperimentConfig, train_device
from lab.server.evaluate import evaluate
from lab.server.fsio import atomic_copy
from lab.server.metrics_io import EVAL_COLUMNS, CsvLog, eval_rank
from lab.server.progress import Progress, TrainHooks, TrainingDiverged, TrainResult
from lab.server.recorder import Recorder
from lab.server.rewind import latest_checkpoint, rewind
from lab.server.run_lock import hold_run_lock
from lab.server.run_status import RunStatus
from lab.server.runs import Run, create_run
from lab.server.warm_start import warm_start

log = logging.getLogger(__name__)


def _next_multiple(step: int, every: int) -> int:
    return (step // every + 1) * every


class _Trainer:
    """State of one train_run call; `__call__` is the learn callback."""

    def __init__(self, run: Run, hooks: TrainHooks) -> None:
        self.run = run
        self.cfg: ExperimentConfig = run.config
        self.hooks = hooks
        self.tc = self.cfg.train
        self.best: dict[str, Any] | None = None
        self.last_eval: dict[str, Any] | None = None
        self.last_eval_step = -1
        self.last_ckpt_step = -1
        self.stop_reason: str | None = None
        # Loaded once, not per evaluation; a Gymnasium env has none (evaluate takes None).
        self.eval_worlds = None if self.cfg.is_gym else self.cfg.make_eval_worlds()
        spec = self.cfg.observation_spec()  # recorded in every checkpoint
        self.observation = None if spec is None else spec.to_dict()
        self._last_progress = 0.0
        self._sps = 0.0
        self._sps_mark: tuple[float, int] | None = None

    # -- setup ------------------------------------------------------------------------------

    def setup(self, resume: bool) -> None:
        ckpt = self.prepare(resume)
        tc = self.tc
        self.agent = make_agent(
            self.cfg.algo.name,
            self.envs.single_observation_space,
            self.envs.single_action_space,
            num_envs=tc.num_envs,
            seed=tc.seed,
            device=self.device,
            **self.cfg.algo.hparams,
        )
        self.attach(ckpt)

    def prepare(self, resume: bool) -> dict[str, Any] | None:
        """Before the agent exists: the device, the run folder made consistent with the latest
        checkpoint (returned; None for a fresh run) and the envs."""
        self.device = train_device(self.tc.device)  # a missing GPU fails before anything else
        ckpt = latest_checkpoint(self.run) if resume else None
        if not resume and (self.run.checkpoints() or self.run.episodes().shape[0]):
            raise ValueError(f"run {self.run.id} already has progress; resume it instead")
        step = int(ckpt["step"]) if ckpt else 0
        rewind(self.run, step, ckpt)
        self.envs = self.cfg.make_train_envs(self.tc.num_envs, self.tc.seed)
        return ckpt

    def attach(self, ckpt: dict[str, Any] | None) -> None:
        """With ``self.agent`` built: the schedule, the recorder, and the checkpoint (or the
        warm start) loaded into the agent."""
        tc = self.tc
        step = int(ckpt["step"]) if ckpt else 0
        sched = ckpt["schedule"] if ckpt else {}
        self.next_eval = sched.get("next_eval", tc.eval_every)
        self.next_ckpt = sched.get("next_ckpt", tc.checkpoint_every)
        self.recorder = Recorder(
            self.run.path,
            tc.num_envs,
            tc.log_every,
            step,
            sched.get("next_log", tc.log_every),
            nav=not self.cfg.is_gym,
        )
        self.evals_log = CsvLog(self.run.path / "evals.csv", EVAL_COLUMNS)
        if tc.init_from is not None and ckpt is None:
            source, parts = warm_start(self.agent, self.cfg, self.run.path.parent)
            log.info("%s: starting from %s (%s)", self.run.id, source, ", ".join(parts))
        if ckpt:
            self.agent.load_state_dict(ckpt["agent"])
            torch.set_rng_state(ckpt["torch_rng"])
            self.best, self.last_eval = ckpt["best"], ckpt["last_eval"]
            self.recorder.active_s = float(ckpt["elapsed_s"])
            self.last_ckpt_step = step
            self.last_eval_step = sched.get("last_eval_step", -1)
            ep = self.run.episodes().tail(100)
            self.recorder.seed_history(
                ep["return"].tolist()[-20:], ep["outcome"].tolist(), int(ckpt["episodes"])
            )
            log.info("%s: resuming from step %d", self.run.id, step)
        self.start_step = step

    # -- the learn callback -------------------------------------------------------------------

    def __call__(self, ls: LoopStep) -> bool:
        rec = self.recorder
        rec.record(ls.step, ls.rewards, ls.terminated, ls.truncated, ls.valid, ls.infos)
        if ls.metrics:
            rec.add_metrics(ls.step, ls.metrics)
        rec.maybe_log(ls.step)
        keep_going = True
        if ls.checkpointable:
            eval_due, ckpt_due = ls.step >= self.next_eval, ls.step >= self.next_ckpt
            # Advance the schedule first: a checkpoint written now must store the next dates.
            if eval_due:
                self.next_eval = _next_multiple(ls.step, self.tc.eval_every)
            if ckpt_due:
                self.next_ckpt = _next_multiple(ls.step, self.tc.checkpoint_every)
            if eval_due:
                keep_going = self.evaluate(ls.step)
            if ckpt_due:
                self.checkpoint(ls.step)
            if self._stop_requested():
                self.stop_reason = self.stop_reason or "stop_event"
                keep_going = False
            if not keep_going:
                self.checkpoint(ls.step)
                return False
        rec.flush_if_due()
        self._maybe_progress(ls.step)
        self._maybe_pause(ls.step)
        return True

    def _stop_requested(self) -> bool:
        ev = self.hooks.stop_event
        return ev is not None and ev.is_set()

    def _maybe_pause(self, step: int) -> None:
        ev = self.hooks.pause_event
        if ev is None or not ev.is_set() or self._stop_requested():
            return
        self.recorder.flush()
        self.run.write_status(status=RunStatus.PAUSED, step=step)
        self._emit(step, RunStatus.PAUSED)
        t0 = time.monotonic()
        while ev.is_set() and not self._stop_requested():
            time.sleep(0.05)
        paused = time.monotonic() - t0
        self.recorder.exclude_pause(paused)
        self._sps_mark = None
        self.run.write_status(status=RunStatus.RUNNING, step=step)
        self._emit(step, RunStatus.RUNNING)

    def _maybe_progress(self, step: int) -> None:
        now = time.monotonic()
        if now - self._last_progress >= self.hooks.progress_interval_s:
            self._emit(step, RunStatus.RUNNING)

    def _emit(self, step: int, status: str) -> None:
        now = time.monotonic()
        self._last_progress = now
        if self._sps_mark is not None and now > self._sps_mark[0]:
            sps = (step - self._sps_mark[1]) / (now - self._sps_mark[0])
            self._sps = sps if self._sps == 0.0 else 0.5 * self._sps + 0.5 * sps
        self._sps_mark = (now, step)
        if self.hooks.on_progress is None:
            return
        remaining = max(self.tc.total_steps - step, 0)
        rec = self.recorder
        self.hooks.on_progress(
            Progress(
                run_id=self.run.id,
                status=status,
                step=step,
                total_steps=self.tc.total_steps,
                steps_per_s=self._sps,
                eta_s=remaining / self._sps if self._sps > 0 else None,
                elapsed_s=rec.elapsed(),
                episodes=rec.episodes,
                mean_return=rec.mean_return(),
                success_rate=rec.success_rate(),
                last_eval=self.last_eval,
            )
        )

    # -- evaluation and checkpoints -----------------------------------------------------------

    def evaluate(self, step: int) -> bool:
        """Evaluate the current policy; returns False when on_eval asks to stop."""
        self.last_eval_step = step
        if self.tc.eval_episodes == 0:
            return True
        result = evaluate(
            self.agent.policy(),
            self.eval_worlds,
            episodes=self.tc.eval_episodes,
            seed=self.tc.eval_seed,
            config=self.cfg,
            device=self.tc.device,
        )
        row = result.to_row(step)
        self.evals_log.append(row)
        self.evals_log.flush()
        self.last_eval = row
        if self.best is None or eval_rank(row) > eval_rank(self.best):
            self.best = row
            self.checkpoint(step)
            ckpts = self.run.checkpoint_dir
            atomic_copy(ckpts / f"step_{step}.pt", ckpts / "best.pt")
        seen = {**row, "elapsed_s": self.recorder.elapsed()}  # when: for time_to_success
        if self.hooks.on_eval is not None and self.hooks.on_eval(step, seen) is False:
            self.stop_reason = "on_eval"
            return False
        target = self.tc.stop_at_success
        if target is not None and row["success_rate"] >= target:
            log.info("%s: success %.3f >= stop_at_success %g at step %d",
                     self.run.id, row["success_rate"], target, step)  # fmt: skip
            self.stop_reason = "stop_at_success"
            return False
        return True

    def checkpoint(self, step: int) -> None:
        if step == self.last_ckpt_step:
            return
        self.recorder.flush()
        state = {
            "step": step,
            "config": self.cfg.to_dict(),
            "agent": self.agent.state_dict(include_buffer=self.tc.save_replay_buffer),
            "policy": self.agent.policy().export_state(),
            "observation": self.observation,
            "torch_rng": torch.get_rng_state(),
            "best": self.best,
            "last_eval": self.last_eval,
            "episodes": self.recorder.episodes,
            "elapsed_s": self.recorder.elapsed(),
            "schedule": {
                "next_eval": self.next_eval,
                "next_ckpt": self.next_ckpt,
                "next_log": self.recorder.next_log,
                "last_eval_step": self.last_eval_step,
            },
        }
        save_checkpoint(self.run.checkpoint_dir / f"step_{step}.pt", state)
        self.last_ckpt_step = step
        self.run.write_status(status=RunStatus.RUNNING, step=step, checkpoint_step=step)

    # -- driver -------------------------------------------------------------------------------

    def train(self) -> TrainResult:
        self.begin()
        try:
            if self.agent.num_steps < self.tc.total_steps:
                self.agent.learn(self.envs, self.tc.total_steps, callback=self)
            step = self.wrap_up()
        except BaseException as err:
            self.fail(err)
            raise
        finally:
            self.envs.close()
        return self.result(step)

    def begin(self) -> None:
        """The run is running (status and first progress report)."""
        self.t0 = time.monotonic()
        self.run.write_status(
            status=RunStatus.RUNNING, step=self.start_step, total_steps=self.tc.total_steps
        )
        self._emit(self.start_step, RunStatus.RUNNING)

    def wrap_up(self) -> int:
        """After learning: the final evaluation and checkpoint (unless a stop wrote them);
        returns the last step."""
        step = self.agent.num_steps
        if self.stop_reason is None:
            if self.last_eval_step != step and step > 0:
                self.evaluate(step)
            self.checkpoint(step)
        self.recorder.maybe_log(step)
        self.recorder.flush()
        return step

    def fail(self, err: BaseException) -> None:
        """Record why training ended abnormally: diverged (a NaN loss), interrupted (Ctrl-C,
        SIGTERM) or failed (any other exception), with the metric rows flushed; a flush that
        fails again (a full disk) is logged, so that it neither hides the first error nor keeps
        the status from being written."""
        try:
            self.recorder.flush()
        except OSError as flush_err:
            log.warning("%s: could not flush the metric files: %s", self.run.id, flush_err)
        if isinstance(err, TrainingDiverged):
            self.run.write_status(status=RunStatus.DIVERGED, step=err.step, error=str(err))
        elif isinstance(err, KeyboardInterrupt):
            self.run.write_status(status=RunStatus.INTERRUPTED)
        elif isinstance(err, Exception):
            self.run.write_status(status=RunStatus.FAILED, error=f"{type(err).__name__}: {err}")

    def result(self, step: int) -> TrainResult:
        """The run's final status (written) and result."""
        # Reaching stop_at_success is the run's goal met: it finished, it was not stopped.
        status = (
            RunStatus.FINISHED
            if self.stop_reason in (None, "stop_at_success")
            else RunStatus.STOPPED
        )
        self.run.write_status(status=status, step=step, error=None)
        self._emit(step, status)
        return TrainResult(
            run=self.run,
            status=status,
            reason=self.stop_reason or "done",
            step=step,
            last_eval=self.last_eval,
            best_eval=self.best,
            wall_s=time.monotonic() - self.t0,
        )


def train_run(
    run: Run | str | Path, *, resume: bool = False, hooks: TrainHooks | None = None
) -> TrainResult:
    """Train `run` in this process until its budget, a stop, or on_eval returning False.

    resume=True continues from the latest checkpoint (or starts over when there is none).
    Raises TrainingDiverged on a NaN/inf loss (the run's status becomes "diverged"), and
    RunLocked (a ValueError), before reading or writing anything, when another process is
    training the run (lab.server.run_lock).
    """
    run = run if isinstance(run, Run) else Run(run)
    with hold_run_lock(run.path), torch_threads(run.config.train.threads):
        trainer = _Trainer(run, hooks or TrainHooks())
        try:
            trainer.setup(resume)
        except KeyboardInterrupt:  # Ctrl-C / SIGTERM while envs and agent are built
            run.write_status(status=RunStatus.INTERRUPTED)
            raise
        return trainer.train()


def train_config(
    config: ExperimentConfig,
    *,
    runs_dir: str | Path = "runs",
    name: str | None = None,
    hooks: TrainHooks | None = None,
) -> TrainResult:
    """Make a run for `config` and train it in this process (what `lab tune` calls per trial)."""
    return train_run(create_run(config, name=name, runs_dir=runs_dir), hooks=hooks)
