"""The learn callback: turns each vector step into episode rows, train-log rows and progress.

It runs once per vector step inside `agent.learn`, so it does only numpy bookkeeping there;
rows are buffered in the CsvLogs and written at flush points (evaluations, checkpoints, every
few seconds). Scheduling decisions (when to evaluate or checkpoint) are left to the trainer.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any

import numpy as np

from lab.server.metrics_io import EPISODE_COLUMNS, TRAIN_BASE_COLUMNS, CsvLog
from lab.server.progress import TrainingDiverged

FLUSH_EVERY_S = 2.0


class Recorder:
    """Per-env running returns/lengths, finished-episode rows, interval means of agent metrics.

    An episode's outcome is its info["outcome"] where the env reports one (the navigation env
    does), else "timeout" when truncated and, when terminated, "collision" for the navigation
    env (``nav``) or "terminated" for a Gymnasium env, which has no success rate either.
    """

    def __init__(
        self, run_path, num_envs: int, log_every: int, step: int, next_log: int, nav: bool = True
    ) -> None:
        self.episodes_log = CsvLog(run_path / "episodes.csv", EPISODE_COLUMNS)
        self.train_log = CsvLog(run_path / "train.csv", TRAIN_BASE_COLUMNS)
        self.ret = np.zeros(num_envs, np.float64)
        self.length = np.zeros(num_envs, np.int64)
        self.log_every = log_every
        self.nav = nav
        self.next_log = next_log
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}
        self.recent_returns: deque[float] = deque(maxlen=20)
        self.recent_success: deque[bool] = deque(maxlen=100)
        self.episodes = 0
        self.start_time = time.monotonic()
        self.active_s = 0.0  # wall time spent training (pauses excluded), for train.csv time_s
        self._log_step, self._log_time = step, time.monotonic()
        self._flush_time = time.monotonic()

    def seed_history(self, returns: list[float], outcomes: list[str], episodes: int) -> None:
        """On resume: continue the recent-episode windows from the kept episodes.csv rows."""
        self.recent_returns.extend(returns)
        if self.nav:
            self.recent_success.extend(o == "goal" for o in outcomes)
        self.episodes = episodes

    def record(
        self,
        step: int,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray,
        infos: dict[str, Any],
    ) -> None:
        """Account one vector step: a `LoopStep`'s arrays. Entries where ``valid`` is False (a
        NEXT_STEP autoreset step: no transition) add nothing; the agent's env loop decided
        that, under whichever autoreset mode the env uses, so it is not re-derived here."""
        if valid.all():  # the common case: every env made a step of its episode
            self.ret += rewards
            self.length += 1
        else:
            self.ret += np.where(valid, rewards, 0.0)
            self.length += valid
        done = (terminated | truncated) & valid
        if not done.any():
            return
        outcomes = infos.get("outcome")
        for i in np.flatnonzero(done):
            outcome = outcomes[i] if outcomes is not None else None
            if not outcome:
                outcome = "timeout" if truncated[i] else "collision" if self.nav else "terminated"
            self.episodes_log.append(
                {
                    "step": step,
                    "env": int(i),
                    "return": float(self.ret[i]),
                    "length": int(self.length[i]),
                    "outcome": outcome,
                }
            )
            self.recent_returns.append(float(self.ret[i]))
            if self.nav:
                self.recent_success.append(outcome == "goal")
            self.episodes += 1
        self.ret[done] = 0.0
        self.length[done] = 0

    def add_metrics(self, step: int, metrics: dict[str, float]) -> None:
        """Accumulate the agent's update metrics; a NaN/inf loss raises TrainingDiverged."""
        for key, value in metrics.items():
            if not math.isfinite(value):
                raise TrainingDiverged(step, key, value)
            self.sums[key] = self.sums.get(key, 0.0) + value
            self.counts[key] = self.counts.get(key, 0) + 1

    def maybe_log(self, step: int) -> None:
        """Write a train.csv row when `step` crossed the next log_every boundary."""
        if step < self.next_log:
            return
        now = time.monotonic()
        sps = (step - self._log_step) / max(now - self._log_time, 1e-9)
        new = sorted(k for k in self.sums if k not in self.train_log.columns)
        if new:
            self.train_log.add_columns(new)
        row = {"step": step, "time_s": round(self.elapsed(), 3), "steps_per_s": round(sps, 2)}
        row.update({k: self.sums[k] / self.counts[k] for k in self.sums})
        self.train_log.append(row)
        self.sums.clear()
        self.counts.clear()
        self._log_step, self._log_time = step, now
        self.next_log = (step // self.log_every + 1) * self.log_every

    def elapsed(self) -> float:
        return self.active_s + (time.monotonic() - self.start_time)

    def exclude_pause(self, paused_s: float) -> None:
        """Do not count a pause in elapsed time or in the next steps/s figure."""
        self.start_time += paused_s
        self._log_time += paused_s

    def flush_if_due(self) -> None:
        if time.monotonic() - self._flush_time >= FLUSH_EVERY_S:
            self.flush()

    def flush(self) -> None:
        self.episodes_log.flush()
        self.train_log.flush()
        self._flush_time = time.monotonic()

    def mean_return(self) -> float | None:
        return float(np.mean(self.recent_returns)) if self.recent_returns else None

    def success_rate(self) -> float | None:
        return float(np.mean(self.recent_success)) if self.recent_success else None
