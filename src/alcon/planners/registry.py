"""Planner names and their factories: the one place that knows every planner (SPEC §7).

:data:`PLANNERS` maps each name to a factory; a variant is the same factory with keywords bound,
e.g. ``alcon:linear`` is ``alcon`` with ``rule="linear"``. Every factory takes the episode's
truth (which only the oracle reads) and its protocol (whose K range sets the fusion's K_max).
The semantic and learned planners are imported only when built, so the geometric ones run
without the ``[semantic]`` and ``[learn]`` extras.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Protocol

from alcon.errors import AlconError
from alcon.learning.fusion import RULES
from alcon.planners.base import Planner
from alcon.planners.geometric import NearestFrontier, Oracle, RandomFrontier
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec


class PlannerFactory(Protocol):
    def __call__(self, *, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner: ...


def _rf(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    return RandomFrontier()


def _nf(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    return NearestFrontier()


def _oracle(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    if truth is None:
        raise AlconError("the oracle planner needs the episode's truth")
    return Oracle(truth)


def _tfp(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    from alcon.planners.tfp import TrainingFreePlanner

    return TrainingFreePlanner()


def _on(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    from alcon.planners.learned import LearnedOn

    return LearnedOn()


def _alc(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    from alcon.planners.learned import LearnedAlc

    return LearnedAlc()


def _alcon(*, truth: EpisodeSpec | None, episode: EpisodeConfig, rule: str | None = None) -> Planner:
    from alcon.learning.fusion import FusionConfig
    from alcon.planners.learned import Alcon

    if rule is None:
        return Alcon(fusion=FusionConfig(k_max_m=episode.k_max_m))
    return Alcon(fusion=FusionConfig(rule=rule, k_max_m=episode.k_max_m), name=f"alcon:{rule}")  # type: ignore[arg-type]


def _alcon_plus(*, truth: EpisodeSpec | None, episode: EpisodeConfig) -> Planner:
    from alcon.planners.belief import BeliefPlanner
    from alcon.planners.learned import LearnedOn

    on = LearnedOn()
    return BeliefPlanner(fallback=on, score_fn=on.tfp.scores)


PLANNER_NAMES: tuple[str, ...] = ("rf", "nf", "tfp", "on", "alc", "alcon", "alcon+", "oracle")
"""Every planner, in report order."""

RULE_VARIANTS: tuple[str, ...] = tuple(f"alcon:{rule}" for rule in RULES)
"""``alcon`` with an explicit w_ALC rule, e.g. ``alcon:linear`` (the K sweep compares them)."""

PLANNERS: dict[str, PlannerFactory] = {
    "rf": _rf,
    "nf": _nf,
    "tfp": _tfp,
    "on": _on,
    "alc": _alc,
    "alcon": _alcon,
    "alcon+": _alcon_plus,
    "oracle": _oracle,
    **{f"alcon:{rule}": partial(_alcon, rule=rule) for rule in RULES},
}
"""Name -> factory, for every planner and variant."""

PlannerSource = str | Planner | Callable[[EpisodeSpec], Planner]
"""What an episode runs: a registered name, a planner instance, or a factory of the episode's truth."""


def _unknown(name: str) -> AlconError:
    return AlconError(f"unknown planner '{name}'; choose from {', '.join(PLANNER_NAMES + RULE_VARIANTS)}")


def make_planner(name: str, *, truth: EpisodeSpec | None = None, episode: EpisodeConfig | None = None) -> Planner:
    """A fresh planner for ``name``; unknown names are refused with the list of known ones."""
    factory = PLANNERS.get(name)
    if factory is None:
        raise _unknown(name)
    return factory(truth=truth, episode=episode if episode is not None else EpisodeConfig())


def parse_planners(text: str) -> tuple[str, ...]:
    """Split a comma-separated list, check every name, keep the given order without repeats."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise AlconError("--planners is empty")
    for n in names:
        if n not in PLANNERS:
            raise _unknown(n)
    return names
