"""`ParameterError`: a bad argument of an engine function, named as the function spells it.

The engine is called from the CLI, the browser UI, tuning workers and scripts; an error that
named a CLI flag ("--episodes") would mislead all but the first. So the engine names the
parameter ("episodes: must be >= 1, got 0") and carries it as ``parameter``; lab/cli.py maps it
to its flag when it prints the error.
"""

from __future__ import annotations


class ParameterError(ValueError):
    """``parameter``: ``problem`` — one line, e.g. "seed: must be in 0..2147483647, got -1"."""

    def __init__(self, parameter: str, problem: str) -> None:
        super().__init__(f"{parameter}: {problem}")
        self.parameter = parameter
        self.problem = problem

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        """Picklable (tuning workers send errors across processes) with both fields."""
        return type(self), (self.parameter, self.problem)
