"""The planner registry: names, variants and what flows from the episode protocol into them."""

from __future__ import annotations

import pytest

from alcon.errors import AlconError
from alcon.learning.fusion import RULES
from alcon.planners.registry import PLANNER_NAMES, PLANNERS, RULE_VARIANTS, make_planner, parse_planners
from alcon.sim.episodes import EpisodeConfig


def test_every_name_and_variant_is_registered_once() -> None:
    assert set(PLANNERS) == set(PLANNER_NAMES) | set(RULE_VARIANTS)
    assert RULE_VARIANTS == tuple(f"alcon:{r}" for r in RULES)


@pytest.mark.parametrize("name", ["rf", "nf"])
def test_geometric_planners_carry_their_registered_name(name: str) -> None:
    assert make_planner(name).name == name


def test_a_rule_variant_says_which_rule_it_is() -> None:
    pytest.importorskip("torch")
    linear = make_planner("alcon:linear")
    assert linear.name == "alcon:linear"
    assert linear.fusion.rule == "linear"  # type: ignore[attr-defined]
    assert make_planner("alcon").name == "alcon"


def test_the_k_range_of_the_protocol_sets_k_max_of_the_fusion() -> None:
    pytest.importorskip("torch")
    planner = make_planner("alcon:linear", episode=EpisodeConfig(k_max_m=10.0))
    # linear: clip(1 - K / K_max): at K = 5 m it is 0.5 with K_max = 10 m (0.1667 with the default 6 m).
    assert planner.fusion.w_alc(5.0) == pytest.approx(0.5)  # type: ignore[attr-defined]
    assert make_planner("alcon:linear").fusion.w_alc(5.0) == pytest.approx(1 / 6)  # type: ignore[attr-defined]


def test_unknown_names_are_refused_with_the_list() -> None:
    with pytest.raises(AlconError, match="unknown planner 'astar'.*alcon:linear"):
        make_planner("astar")
    with pytest.raises(AlconError, match="unknown planner 'x'"):
        parse_planners("rf,x")
    assert parse_planners(" nf,rf,nf ,alcon:exp") == ("nf", "rf", "alcon:exp")
    with pytest.raises(AlconError, match="empty"):
        parse_planners(" , ")
