"""Does a Gymnasium ``TimeLimit`` around this env truncate the step being taken?

A ``TimeLimit`` decides to truncate only after the env's ``step`` has returned, and it passes
the env's ``info`` on unchanged. So a limit the env cannot see (a user's own
``TimeLimit(NavEnv(), 100)``, ``gymnasium.make(..., max_episode_steps=100)``, a ``TimeLimit``
put around the project's wrappers) would end an episode with ``info["outcome"] = None``.

The env is the only code that writes ``info``, and a ``TimeLimit``'s decision is known before
it is taken: it truncates when ``elapsed + 1 >= max_episode_steps`` (it counts the step after
the env returns). So ``NavEnv.step`` asks this module whether a ``TimeLimit`` whose ``step`` is
calling it — found on the call stack, the only link from an env to the wrappers around it —
is about to truncate, and reports "timeout" when one is. Truncations by other wrappers cannot
be foreseen this way: ``lab.sim.TimeoutOutcome`` outside them reports those.
"""

from __future__ import annotations

import sys

import gymnasium as gym
from gymnasium.wrappers import TimeLimit

_TIME_LIMIT_STEP = TimeLimit.step.__code__
MAX_DEPTH = 64  # frames searched above env.step: wrapper stacks are a few frames each


def time_limit_truncates(env: gym.Env) -> bool:
    """True when some ``TimeLimit`` wrapping ``env`` (directly or through other wrappers) is
    in the middle of calling ``env.step`` and will truncate this step. Costs ~2 µs."""
    frame = sys._getframe(1)
    for _ in range(MAX_DEPTH):
        if frame is None:
            return False
        if frame.f_code is _TIME_LIMIT_STEP:
            wrapper = frame.f_locals.get("self")
            if _will_truncate(wrapper) and wrapper.unwrapped is env:
                return True
        frame = frame.f_back
    return False


def _will_truncate(wrapper: object) -> bool:
    """A TimeLimit's own test, one step early (its counter is raised after the env returns)."""
    elapsed = getattr(wrapper, "_elapsed_steps", None)
    limit = getattr(wrapper, "_max_episode_steps", None)
    return isinstance(elapsed, int) and isinstance(limit, int) and elapsed + 1 >= limit
