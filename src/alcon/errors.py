"""The package's one error type for user mistakes: bad files, bad options, bad values."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


class AlconError(Exception):
    """A refusal a user can act on: one line naming the input and the problem.

    The CLI prints ``str(err)`` on stderr and exits with code 2, never a traceback.
    """

    def __init__(self, problem: str, source: str | Path | None = None) -> None:
        self.problem = problem
        self.source = None if source is None else str(source)
        # One line whatever a file name or value holds: line breaks are shown escaped.
        text = problem if self.source is None else f"{self.source}: {problem}"
        super().__init__(text.replace("\r", "\\r").replace("\n", "\\n"))


def finite(value: Any, what: str) -> float:
    """``value`` as a finite float, or an :class:`AlconError` naming ``what``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise AlconError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise AlconError(f"{what} must be finite, got {out}")
    return out
