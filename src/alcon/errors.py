"""The package's one error type for user mistakes: bad files, bad options, bad values."""

from __future__ import annotations

from pathlib import Path


class AlconError(Exception):
    """A refusal a user can act on: one line naming the input and the problem.

    The CLI prints ``str(err)`` on stderr and exits with code 2, never a traceback.
    """

    def __init__(self, problem: str, source: str | Path | None = None) -> None:
        self.problem = problem
        self.source = None if source is None else str(source)
        super().__init__(problem if self.source is None else f"{self.source}: {problem}")
