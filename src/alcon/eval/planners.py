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


RULE_VARIANTS: tuple[str, ...] = tuple(f"alcon:{rule}" for rule in FUSION_RULES)
"""``alcon`` with an explicit w_ALC rule, e.g. ``alcon:linear`` (the K-sweep compares them)."""


def make_planner(name: str) -> Planner:
    """A fresh planner for ``name``; unknown names are refused with the list of known ones."""
    if name in RULE_VARIANTS:
        from alcon.learning.fusion import FusionConfig
        from alcon.learning.planners import Alcon

        return Alcon(fusion=FusionConfig(rule=name.split(":", 1)[1]))  # type: ignore[arg-type]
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
            from alcon.learning.planners import Alcon

            return Alcon()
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
        if n not in PLANNER_NAMES and n not in RULE_VARIANTS:
            raise AlconError(f"unknown planner '{n}'; choose from {', '.join(PLANNER_NAMES)}")
    return names
