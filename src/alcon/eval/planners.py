"""Planner names and construction: the one place that knows every planner (SPEC §7)."""

from __future__ import annotations

from alcon.errors import AlconError
from alcon.planning.base import Planner
from alcon.planning.geometric import NearestFrontier, Oracle, RandomFrontier

PLANNER_NAMES: tuple[str, ...] = ("rf", "nf", "oracle")
"""Every planner, in report order."""


def make_planner(name: str) -> Planner:
    """A fresh planner for ``name``; unknown names are refused with the list of known ones."""
    match name:
        case "rf":
            return RandomFrontier()
        case "nf":
            return NearestFrontier()
        case "oracle":
            return Oracle()
    raise AlconError(f"unknown planner '{name}'; choose from {', '.join(PLANNER_NAMES)}")


def parse_planners(text: str) -> tuple[str, ...]:
    """Split a comma-separated list, check every name, keep the given order without repeats."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise AlconError("--planners is empty")
    for n in names:
        if n not in PLANNER_NAMES:
            raise AlconError(f"unknown planner '{n}'; choose from {', '.join(PLANNER_NAMES)}")
    return names
