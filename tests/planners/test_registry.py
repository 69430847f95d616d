"""The planner registry: names, variants and what flows from the episode protocol into them."""

from __future__ import annotations

import pytest

from alcon.errors import AlconError
from alcon.learning.fusion import RULES
from alcon.planners.registry import CALIBRATED, PLANNER_NAMES, PLANNERS, RULE_VARIANTS, make_planner, needs_truth, parse_planners
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.robot import RobotModel


def test_every_name_and_variant_is_registered_once() -> None:
    # alcon+reg and oracle-undrifted (issue 25) are registered but, like the rule variants, run only when named.
    assert set(PLANNERS) == set(PLANNER_NAMES) | set(RULE_VARIANTS) | {"alcon+reg", "oracle-undrifted"}
    assert not PLANNERS["alcon+reg"].default and not PLANNERS["oracle-undrifted"].default
    assert RULE_VARIANTS == tuple(f"alcon:{r}" for r in RULES)
    # The default set is the entries' declared property: the nine planners, not the rule variants.
    assert PLANNER_NAMES == ("rf", "nf", "tfp", "on", "alc", "alcon", "alcon+", "oracle", "oracle-map")
    assert not any(PLANNERS[v].default for v in RULE_VARIANTS)


def test_only_the_oracles_declare_that_they_need_the_truth() -> None:
    assert [n for n in PLANNERS if needs_truth(n)] == ["oracle", "oracle-map", "oracle-undrifted"]
    with pytest.raises(AlconError, match="the oracle planner needs the episode's truth"):
        make_planner("oracle")
    with pytest.raises(AlconError, match="unknown planner 'astar'"):
        needs_truth("astar")


def test_the_truth_reaches_only_a_factory_whose_class_declares_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from dataclasses import replace

    from alcon.planners import registry
    from alcon.planners.geometric import RandomFrontier

    seen: list[object] = []

    def spy(**kw: object) -> RandomFrontier:
        seen.append(kw["truth"])
        return RandomFrontier()

    monkeypatch.setitem(registry.PLANNERS, "rf", replace(PLANNERS["rf"], factory=spy))
    make_planner("rf", truth="the truth")  # type: ignore[arg-type]
    assert seen == [None]


def test_the_robot_model_reaches_alcon_plus() -> None:
    pytest.importorskip("torch")
    wide = RobotModel(radius_m=0.35)
    assert make_planner("alcon+", robot=wide).robot is wide  # type: ignore[attr-defined]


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


def test_alcon_is_the_calibrated_rule_and_falls_back_to_linear_with_one_warning(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    pytest.importorskip("torch")
    from alcon.learning import calibration

    assert CALIBRATED == ("alcon", "alcon:inverse-variance")
    shipped = make_planner("alcon")
    assert shipped.fusion.rule == "inverse-variance" and shipped.resolved.calibration is not None  # type: ignore[attr-defined]
    monkeypatch.setattr(calibration, "_shipped", lambda: tmp_path / "calibration.json")  # no such file
    with pytest.warns(calibration.CalibrationWarning, match="calibration file not found.*linear") as caught:
        planners = [make_planner("alcon"), make_planner("alcon:inverse-variance"), make_planner("alcon")]
    assert len(caught) == 1
    assert [p.name for p in planners] == ["alcon", "alcon:inverse-variance", "alcon"]
    for p in planners:
        assert p.fusion.rule == "linear" and p.resolved.fallback  # type: ignore[attr-defined]
        assert p.fusion.w_alc(3.0) == pytest.approx(0.5)  # type: ignore[attr-defined]


def test_oracle_map_is_registered() -> None:
    assert "oracle-map" in PLANNER_NAMES and PLANNER_NAMES[-2:] == ("oracle", "oracle-map")


def test_true_graphs_are_cached_within_a_byte_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    from alcon.planners import registry
    from alcon.sim.scene import ByteLru

    graphs = ByteLru(1, registry._true_graph_bytes)  # one byte: only the newest stays
    monkeypatch.setattr(registry, "TRUE_GRAPHS", graphs)
    grid, graph = registry.true_graph("procedural:0", None, RobotModel())
    # A map's entry is its uint8 grid plus the graph's bool mask: 2 bytes a cell.
    assert graphs.nbytes == 2 * grid.cells.size and graph.mask.shape == grid.shape
    assert registry.true_graph("procedural:0", None, RobotModel())[1] is graph
    registry.true_graph("procedural:1", None, RobotModel())
    assert list(graphs) == [("procedural:1", None, RobotModel())]
