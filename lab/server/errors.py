"""`ParameterError`: a bad argument of an engine function, named as the function spells it.

The engine is called from the CLI, the browser UI, tuning workers and scripts; an error that
named a CLI flag ("--episodes") would mislead all but the first. So the engine names the
parameter ("episodes: must be >= 1, got 0") and carries it as ``parameter``; lab/cli.py maps it
to its flag when it prints the error. A problem that names other parameters too (arguments
that cannot go together) lists them in ``mentions`` and writes ``{}`` where each one goes, so
that the CLI names those by their flags as well.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence


class ParameterError(ValueError):
    """``parameter``: ``problem`` — one line, e.g. "seed: must be in 0..2147483647, got -1",
    or with ``mentions``: ``ParameterError("world", "cannot be combined with {}",
    ["experiment"])`` reads "world: cannot be combined with experiment"."""

    def __init__(self, parameter: str, problem: str, mentions: Sequence[str] = ()) -> None:
        self.parameter = parameter
        self.template = problem
        self.mentions = tuple(mentions)
        self.problem = self._fill(str)
        super().__init__(f"{parameter}: {self.problem}")

    def _fill(self, name: Callable[[str], str]) -> str:
        return self.template.format(*map(name, self.mentions)) if self.mentions else self.template

    def worded(self, name: Callable[[str], str]) -> str:
        """The message with the parameter and every mentioned one spelled ``name(parameter)``
        (the CLI: its flag)."""
        return f"{name(self.parameter)}: {self._fill(name)}"

    def __reduce__(self) -> tuple[type, tuple[str, str, tuple[str, ...]]]:
        """Picklable (tuning workers send errors across processes) with every field."""
        return type(self), (self.parameter, self.template, self.mentions)
