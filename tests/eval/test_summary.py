"""``build_summary`` on hand-made episode rows (SPEC §13 summary.json)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import SummaryHeader, build_summary, paired_summary, planner_summary, workspace_set

# planner, episode, spl, success, soft_spl, dtg_m, path_m, decisions, decision_ms_median
TABLE = [
    ("rf", 0, 0.5, 1, 0.5, 0.0, 10.0, 8, 1.0),
    ("rf", 1, 0.0, 0, 0.2, 4.0, 30.0, 60, 2.0),
    ("rf", 2, 0.25, 1, 0.25, 0.0, 16.0, 12, 4.0),
    ("nf", 0, 1.0, 1, 1.0, 0.0, 5.0, 3, 1.5),
    ("nf", 1, 0.5, 1, 0.5, 0.0, 12.0, 9, 2.5),
    ("nf", 2, 0.25, 1, 0.25, 0.0, 16.0, 14, 3.5),
    ("oracle", 0, 1.0, 1, 1.0, 0.0, 5.0, 2, 0.5),
    ("oracle", 2, 0.75, 1, 0.75, 0.0, 5.3, 4, 0.7),  # episode 1 missing for the oracle
]
HEADER: SummaryHeader = {
    "alcon_version": "0.1.0", "seed": 3, "episodes": 3, "budget": {"decisions": 60, "path_m": 150.0},
    "workspaces": ["procedural:0"], "k_range_m": [0.5, 6.0], "prior_failure_rate": 0.0, "n_targets": 1,
    "rf_decisions": 5, "furnish": {"enabled": True, "seed": 0}, "skipped_episodes": 0,
    "calibration": {"used_by": [], "file": "calibration.json", "sha256": None, "fallback": False, "problem": None},
}


@pytest.fixture(scope="module")
def rows(make_row: Callable[..., EpisodeRow]) -> list[EpisodeRow]:
    return [
        make_row(planner=p, episode=e, spl=spl, success=ok, soft_spl=soft, dtg_m=dtg, path_m=path, decisions=dec, decision_ms_median=ms)
        for p, e, spl, ok, soft, dtg, path, dec, ms in TABLE
    ]


def test_planner_means_are_the_hand_computed_ones(rows: list[EpisodeRow]) -> None:
    s = build_summary(HEADER, ("rf", "nf", "oracle"), rows)
    rf = s["planners"]["rf"]
    assert rf["n"] == 3
    assert rf["spl"] == pytest.approx(0.25)  # (0.5 + 0 + 0.25) / 3
    assert rf["success_rate"] == pytest.approx(2 / 3)
    assert rf["soft_spl"] == pytest.approx(0.95 / 3)
    assert rf["dtg_m"] == pytest.approx(4 / 3)
    assert rf["path_m"] == pytest.approx(56 / 3)
    assert rf["decisions"] == pytest.approx(80 / 3)
    assert rf["decision_ms_median"] == pytest.approx(2.0)
    lo, hi = rf["spl_ci95"]
    assert lo <= 0.25 <= hi
    nf = s["planners"]["nf"]
    assert nf["spl"] == pytest.approx(1.75 / 3)
    assert nf["success_rate"] == 1.0
    assert nf["decision_ms_median"] == pytest.approx(2.5)
    assert planner_summary("nf", [r for r in rows if r.planner == "nf"]) == nf
    oracle = s["planners"]["oracle"]
    assert oracle["n"] == 2 and oracle["spl"] == pytest.approx(0.875)
    assert oracle["decision_ms_median"] == pytest.approx(0.6)  # median of two is their mean


def test_header_is_kept_and_every_planner_key_is_present(rows: list[EpisodeRow]) -> None:
    s = build_summary(HEADER, ("rf", "nf", "oracle"), rows)
    assert {k: v for k, v in s.items() if k in HEADER} == HEADER
    assert list(s["planners"]) == ["rf", "nf", "oracle"]
    keys = {"n", "spl", "spl_ci95", "success_rate", "soft_spl", "dtg_m", "path_m", "decisions", "decision_ms_median"}
    for p in s["planners"].values():
        assert keys <= set(p)
    json.dumps(s)  # serialisable


def test_paired_keys_are_later_minus_earlier_in_the_given_order(rows: list[EpisodeRow]) -> None:
    s = build_summary(HEADER, ("rf", "nf", "oracle"), rows)
    assert list(s["paired"]) == ["nf-rf", "oracle-rf", "oracle-nf"]
    flipped = build_summary(HEADER, ("nf", "rf"), rows)
    assert list(flipped["paired"]) == ["rf-nf"]
    assert flipped["paired"]["rf-nf"]["delta_spl"] == pytest.approx(-s["paired"]["nf-rf"]["delta_spl"])


def test_paired_deltas_use_the_common_episodes(rows: list[EpisodeRow]) -> None:
    p = paired_summary(("rf", "nf", "oracle"), rows)
    # nf - rf per episode: 0.5, 0.5, 0.0 -> mean 1/3
    assert p["nf-rf"]["delta_spl"] == pytest.approx(1 / 3)
    assert p["nf-rf"]["n"] == 3
    lo, hi = p["nf-rf"]["ci95"]
    assert lo <= 1 / 3 <= hi and lo >= 0.0 and hi <= 0.5
    # oracle - rf on episodes 0 and 2 only: 0.5, 0.5 -> 0.5 with a zero-width CI
    assert p["oracle-rf"]["n"] == 2
    assert p["oracle-rf"]["delta_spl"] == pytest.approx(0.5)
    assert p["oracle-rf"]["ci95"] == pytest.approx([0.5, 0.5])
    # oracle - nf on episodes 0 and 2: 0.0, 0.5 -> 0.25
    assert p["oracle-nf"]["delta_spl"] == pytest.approx(0.25)


def test_identical_planners_have_zero_delta(rows: list[EpisodeRow]) -> None:
    rf = [r for r in rows if r.planner == "rf"]
    p = paired_summary(("a", "b"), [replace(r, planner="a") for r in rf] + [replace(r, planner="b") for r in rf])
    assert p["b-a"]["delta_spl"] == 0.0 and p["b-a"]["ci95"] == [0.0, 0.0]


def test_summary_is_a_pure_function_of_the_rows(rows: list[EpisodeRow]) -> None:
    a = build_summary(HEADER, ("rf", "nf", "oracle"), rows)
    b = build_summary(HEADER, ("rf", "nf", "oracle"), list(reversed(rows)))
    assert a == b


def test_a_planner_without_rows(rows: list[EpisodeRow]) -> None:
    s = build_summary(HEADER, ("rf", "ghost"), rows)
    g = s["planners"]["ghost"]
    assert g["n"] == 0
    assert np.isnan(g["spl"]) and np.isnan(g["decision_ms_median"])
    assert s["paired"]["ghost-rf"]["n"] == 0


# Per workspace set: two apartments, a building floor and a procedural home. Episodes 0 and 1 are
# apartments, 2 a building floor, 3 a procedural home; planners a and b.
SET_TABLE = [
    ("a", 0, "/maps/apartments/r2v_1.yaml", 0.4),
    ("b", 0, "/maps/apartments/r2v_1.yaml", 0.5),
    ("a", 1, "/maps/apartments/r2v_2.yaml", 0.2),
    ("b", 1, "/maps/apartments/r2v_2.yaml", 0.4),
    ("a", 2, "/maps/buildings/GDC4.yaml", 0.6),
    ("b", 2, "/maps/buildings/GDC4.yaml", 0.1),
    ("a", 3, "procedural:7", 0.3),
]
SET_HEADER: SummaryHeader = {**HEADER, "episodes": 4,
                             "workspaces": ["/maps/apartments/r2v_1.yaml", "/maps/apartments/r2v_2.yaml", "/maps/buildings/GDC4.yaml",
                                            "procedural:7"]}


@pytest.fixture(scope="module")
def set_rows(make_row: Callable[..., EpisodeRow]) -> list[EpisodeRow]:
    return [make_row(planner=p, episode=e, workspace=w, spl=spl) for p, e, w, spl in SET_TABLE]


def test_workspace_sets_are_folders_or_procedural() -> None:
    assert workspace_set("/work/shared/data/workspaces/apartments/r2v_0001.yaml") == "apartments"
    assert workspace_set("../data/buildings/willow_full.yaml") == "buildings"
    assert workspace_set("procedural:12") == "procedural"
    assert workspace_set("plan.yaml") == "."


def test_per_set_blocks_on_hand_made_rows(set_rows: list[EpisodeRow]) -> None:
    s = build_summary(SET_HEADER, ("a", "b"), set_rows)
    assert list(s["sets"]) == ["apartments", "buildings", "procedural"]
    apt, bld, proc = (s["sets"][k] for k in ("apartments", "buildings", "procedural"))
    assert (apt["episodes"], bld["episodes"], proc["episodes"]) == (2, 1, 1)
    assert apt["planners"]["a"]["spl"] == pytest.approx(0.3) and apt["planners"]["b"]["spl"] == pytest.approx(0.45)
    assert apt["planners"]["a"]["n"] == 2
    # b − a per apartment episode: +0.1, +0.2
    assert apt["paired"]["b-a"]["delta_spl"] == pytest.approx(0.15) and apt["paired"]["b-a"]["n"] == 2
    lo, hi = apt["paired"]["b-a"]["ci95"]
    assert 0.1 - 1e-9 <= lo <= 0.15 <= hi <= 0.2 + 1e-9
    assert bld["paired"]["b-a"]["delta_spl"] == pytest.approx(-0.5) and bld["paired"]["b-a"]["ci95"] == pytest.approx([-0.5, -0.5])
    assert proc["planners"]["b"]["n"] == 0 and proc["paired"]["b-a"]["n"] == 0
    # the pooled block is all of them: a 1.5 / 4, b 1.0 / 3; b − a on episodes 0..2: 0.1, 0.2, −0.5
    assert s["planners"]["a"]["spl"] == pytest.approx(0.375) and s["planners"]["b"]["spl"] == pytest.approx(1 / 3)
    assert s["paired"]["b-a"]["delta_spl"] == pytest.approx(-0.2 / 3) and s["paired"]["b-a"]["n"] == 3


def test_a_set_block_is_the_set_rows_summary(set_rows: list[EpisodeRow]) -> None:
    # the set's block is planner_summary on its rows, with the bootstrap stream named after the set
    apt = [r for r in set_rows if r.workspace.startswith("/maps/apartments/")]
    s = build_summary(SET_HEADER, ("a", "b"), apt)
    assert s["sets"]["apartments"]["planners"]["a"]["spl"] == s["planners"]["a"]["spl"]
    mine = planner_summary("a", [r for r in apt if r.planner == "a"], scope="apartments")
    assert s["sets"]["apartments"]["planners"]["a"]["spl_ci95"] == mine["spl_ci95"]
    # the header's sets without rows still get a block
    assert s["sets"]["buildings"]["planners"]["a"]["n"] == 0
