"""Training the seeds of one experiment together: one batched seed group, S run folders.

`train_batched` takes the runs of one group — the same config but for ``train.seed`` — and
trains them in this process as one batched learner (`~lab.algos.make_seed_group`: a
SeedGroup for DDPG, TD3, SAC, a PPOSeedGroup for PPO). Everything a run has alone it has
here: each seed keeps its own folder, metric files, evaluations, checkpoints, status and
schedule, written by the same per-run trainer (lab.server.training), and its
checkpoints are an unbatched agent's, so `lab eval`, `lab train --resume` of that one run, the
UI and warm starts read them as any run's. Each seed also trains on its own vector env, built
exactly as its run alone builds it (``make_train_envs(num_envs, seed)``), so seed k sees the
episodes it would see alone.

A seed that fails — a NaN loss (status "diverged", with the metric and step), or an error in
its own files or evaluation (status "failed") — stops alone; the others finish. Ctrl-C or
SIGTERM interrupts them all. Resume: each run resumes from its latest checkpoint, and the
group needs them at one step (checkpoints of a batched group are written at the same steps);
otherwise resume the runs one by one. Runs that already finished are left as they are.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from contextlib import ExitStack

from lab.algos import Agent, NonFiniteLoss, PPOSeedGroup, SeedGroup, make_seed_group
from lab.algos.devices import torch_threads
from lab.server.errors import ParameterError
from lab.server.progress import TrainHooks, TrainingDiverged, TrainResult
from lab.server.run_lock import hold_run_lock
from lab.server.runs import Run
from lab.server.trainable import check_group_memory
from lab.server.training import _Trainer

log = logging.getLogger(__name__)


class _SeedTrainer(_Trainer):
    """One seed's trainer: everything per run as alone; its agent is the group's member."""

    def __init__(self, run: Run, hooks: TrainHooks) -> None:
        super().__init__(run, hooks)
        self.group: SeedGroup | PPOSeedGroup | None = None
        self.index = 0

    @property
    def agent(self) -> Agent:
        """Seed ``index``'s stand-alone agent, brought up to date from the batched core."""
        assert self.group is not None
        return self.group.member(self.index)


def _check_one_config(runs: list[Run]) -> None:
    """A ParameterError unless the runs' configs agree but for ``train.seed`` (and name)."""
    first = None
    for run in runs:
        cfg = run.config.to_dict()
        cfg["train"] = {k: v for k, v in cfg["train"].items() if k != "seed"}
        cfg.pop("name", None)
        if first is None:
            first = cfg
        elif cfg != first:
            raise ParameterError(
                "runs", f"batched seeds need one config but for train.seed; {run.id} differs"
            )


def train_batched(
    runs: list[Run],
    *,
    resume: bool = False,
    hooks: TrainHooks | Sequence[TrainHooks] | None = None,
) -> list[TrainResult | None]:
    """Train ``runs`` (seeds of one config) as one batched learner; see the module. ``hooks``:
    the same for every run, or one per run (a run's stop event stops that seed alone; a
    pause event, waited on inside the step, pauses the group).

    Returns per run its result, or None where it failed or diverged (its status says why).
    Raises a ParameterError before training when the runs do not fit one group (different
    configs, seeds repeated, resumed checkpoints at different steps) and RunLocked when
    another process trains one of them.
    """
    if len(runs) < 1:
        raise ParameterError("runs", "give at least one run")
    _check_one_config(runs)
    cfg = runs[0].config
    check_group_memory(cfg, len(runs))
    seeds = [r.config.train.seed for r in runs]
    if len(set(seeds)) != len(seeds):
        raise ParameterError("runs", f"seeds must be distinct, got {seeds}")
    per_run = list(hooks) if isinstance(hooks, Sequence) else [hooks or TrainHooks()] * len(runs)
    if len(per_run) != len(runs):
        raise ParameterError("hooks", f"one per run ({len(runs)}), got {len(per_run)}")
    with ExitStack() as stack:
        stack.enter_context(torch_threads(cfg.train.threads))
        for run in runs:
            stack.enter_context(hold_run_lock(run.path))
        trainers = [_SeedTrainer(run, h) for run, h in zip(runs, per_run, strict=True)]
        ckpts = [t.prepare(resume) for t in trainers]
        try:
            envs = trainers[0].envs
            group = make_seed_group(
                cfg.algo.name,
                envs.single_observation_space,
                envs.single_action_space,
                seeds=seeds,
                num_envs=cfg.train.num_envs,
                device=trainers[0].device,
                **cfg.algo.hparams,
            )
            for k, (t, ckpt) in enumerate(zip(trainers, ckpts, strict=True)):
                t.group, t.index = group, k
                t.attach(ckpt)
            group.stack()
            steps = sorted({t.agent.num_steps for t in trainers})
            if len(steps) > 1:
                raise ParameterError(
                    "runs", f"the seeds' checkpoints are at steps {steps}; resume them one by one"
                )
            return _train(group, trainers)
        finally:
            for t in trainers:
                t.envs.close()


def _train(
    group: SeedGroup | PPOSeedGroup, trainers: list[_SeedTrainer]
) -> list[TrainResult | None]:
    total = trainers[0].tc.total_steps
    for t in trainers:
        t.begin()
    try:
        group.learn([t.envs for t in trainers], total, trainers)
    except BaseException as err:  # Ctrl-C, SIGTERM, or a fault of the group itself
        for t in trainers:
            t.fail(err)
        raise
    results: list[TrainResult | None] = []
    for k, t in enumerate(trainers):
        failure = group.failures.get(k)
        if failure is None:
            try:
                results.append(t.result(t.wrap_up()))
                continue
            except Exception as err:
                failure = err
        if isinstance(failure, NonFiniteLoss):
            failure = TrainingDiverged(failure.step, failure.key, failure.value)
        t.fail(failure)
        log.error("%s: %s", t.run.id, failure)
        results.append(None)
    return results
