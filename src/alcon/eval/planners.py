"""Planner names and construction: the one place that knows every planner (SPEC §7).

The semantic and learned planners are imported only when asked for, so the geometric ones run
without the ``[semantic]`` and ``[learn]`` extras.
"""

from __future__ import annotations

from alcon.errors import AlconError
from alcon.planning.base import Planner
from alcon.planning.geometric import NearestFrontier, Oracle, RandomFrontier

PLANNER_NAMES: tuple[str, ...] = ("rf", "nf", "tfp", "on", "alc", "alcon", "alcon+", "oracle")
"""Every planner, in report order."""

FUSION_RULES: tuple[str, ...] = ("inverse-variance", "linear", "exp")


def make_planner(name: str, fusion_rule: str = "inverse-variance") -> Planner:
    """A fresh planner for ``name``; unknown names are refused with the list of known ones."""
    match name:
        case "rf":
            return RandomFrontier()
        case "nf":
            return NearestFrontier()
        case "oracle":
            return Oracle()
        case "tfp":
            from alcon.semantics.tfp import TrainingFreePlanner

            return TrainingFreePlanner()
        case "on":
            from alcon.learning.planners import LearnedOn

            return LearnedOn()
        case "alc":
            from alcon.learning.planners import LearnedAlc

            return LearnedAlc()
        case "alcon":
            from alcon.learning.fusion import FusionConfig
            from alcon.learning.planners import Alcon

            return Alcon(fusion=FusionConfig(rule=fusion_rule))  # type: ignore[arg-type]
        case "alcon+":
            from alcon.learning.belief import BeliefPlanner
            from alcon.learning.planners import LearnedOn

            on = LearnedOn()
            return BeliefPlanner(fallback=on, score_fn=lambda d: on.tfp.score_map(d.obs))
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
