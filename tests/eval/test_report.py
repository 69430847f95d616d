"""``report.md`` and the printed summary: every pair in the report, two references in print, and the
phase-2 blocks beside the pooled and per-set ones (SPEC §5, §13)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from alcon.eval import report
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import Summary, SummaryHeader, build_summary

# Per episode: SPL of rf, nf, alc, oracle. Episodes 0 and 1 are decided in phase 1 (every planner
# succeeds at decision 2); 2–4 are not (decision 9). nf has the best pooled SPL but the oracle.
SPL = {0: (0.9, 0.9, 0.9, 0.9), 1: (0.8, 0.8, 0.8, 0.8), 2: (0.1, 0.6, 0.4, 0.9), 3: (0.2, 0.5, 0.3, 0.8), 4: (0.0, 0.4, 0.5, 0.7)}
PLANNERS = ("rf", "nf", "alc", "oracle")
MAPS = {0: "/m/apartments/a.yaml", 1: "/m/apartments/a.yaml", 2: "/m/apartments/b.yaml", 3: "/m/buildings/c.yaml", 4: "/m/buildings/c.yaml"}
HEADER: SummaryHeader = {
    "alcon_version": "0", "seed": 0, "episodes": 5, "budget": {"decisions": 60, "path_m": 150.0},
    "workspaces": ["/m/apartments/a.yaml", "/m/apartments/b.yaml", "/m/buildings/c.yaml"], "k_range_m": [0.5, 6.0],
    "prior_failure_rate": 0.0, "n_targets": 1, "rf_decisions": 5, "furnish": {"enabled": True, "seed": 0}, "skipped_episodes": 0,
    "calibration": {"used_by": [], "file": "calibration.json", "sha256": None, "fallback": False, "problem": None},
    "oracles": ["oracle"],
}


@pytest.fixture(scope="module")
def summary(make_row: Callable[..., EpisodeRow]) -> Summary:
    rows = [make_row(planner=p, episode=e, workspace=MAPS[e], spl=v, success=1, decisions=2 if e < 2 else 9)
            for e, values in SPL.items() for p, v in zip(PLANNERS, values, strict=True)]
    return build_summary(HEADER, PLANNERS, rows)


def line_of(text: str, start: str, after: str) -> str:
    """The first line starting with ``start`` below the line ``after``."""
    lines = text.splitlines()
    return next(line for line in lines[lines.index(after):] if line.startswith(start))


def test_the_best_planner_is_not_an_oracle(summary: Summary) -> None:
    # pooled SPL: rf 2.0 / 5, nf 3.2 / 5, alc 2.9 / 5, oracle 4.1 / 5
    assert report.best_planner(summary) == "nf"
    assert report.references(summary) == ["nf", "rf"]
    everyone = {**summary, "oracles": []}
    assert report.best_planner(everyone) == "oracle"  # type: ignore[arg-type]
    only_oracle = build_summary({**HEADER, "oracles": ["oracle"]}, ("oracle",), [])
    assert report.best_planner(only_oracle) is None and report.references(only_oracle) == []


def test_the_reference_table_has_each_planner_against_best_and_rf(summary: Summary) -> None:
    table = report.reference_table(summary["phase2"], ["nf", "rf"])
    assert table is not None
    lines = table.splitlines()
    assert lines[0] == "| planner | − nf | paired 95% CI | n | − rf | paired 95% CI | n |"
    assert len(lines) == 2 + len(PLANNERS)  # one row per planner, not one per pair
    # phase 2 is episodes 2–4: rf 0.1, 0.2, 0.0; nf 0.6, 0.5, 0.4; alc 0.4, 0.3, 0.5; oracle 0.9, 0.8, 0.7
    assert lines[2].startswith("| rf | -0.400 | [-0.500, -0.300] | 3 | — | | |")  # rf − nf = −0.5, −0.3, −0.4
    assert lines[3].startswith("| nf | — | | | +0.400 | [+0.300, +0.500] | 3 |")
    assert lines[4].startswith("| alc | -0.100 |")  # alc − nf = −0.2, −0.2, +0.1
    assert "| +0.300 |" in lines[4]  # alc − rf = 0.3, 0.1, 0.5
    assert lines[5].startswith("| oracle | +0.300 | [+0.300, +0.300] | 3 | +0.700 |")
    assert report.reference_table(summary["phase2"], []) is None


def test_printed_summary_is_pooled_then_phase2_then_sets(summary: Summary) -> None:
    text = report.printed_summary(summary)
    assert text.startswith("## All sets pooled\n")
    assert ("Decided in phase 1: 2 of 5 episodes (every planner recognised the target within the first 5 decisions, "
            "which are random and the same for every planner); phase 2 is the other 3.") in text
    assert "## Phase 2 (3 episodes; 2 decided in phase 1 left out)" in text
    assert "\n## Set `apartments` (3 episodes, 2 decided in phase 1)\n" in text
    assert "\n## Set `buildings` (2 episodes, 0 decided in phase 1)\n" in text
    assert "Paired ΔSPL (same episodes) against `nf` (best non-oracle, pooled SPL) and `rf`:" in text
    # pooled: nf − rf = 0, 0, 0.5, 0.3, 0.4 -> +0.240; phase 2: +0.400; buildings: 0.3, 0.4 -> +0.350
    assert "| +0.240 |" in line_of(text, "| nf | —", "## All sets pooled")
    assert "| +0.400 |" in line_of(text, "| nf | —", "## Phase 2 (3 episodes; 2 decided in phase 1 left out)")
    assert "| +0.350 |" in line_of(text, "| nf | —", "## Set `buildings` (2 episodes, 0 decided in phase 1)")
    assert "| a | b |" not in text  # the full matrix is for report.md
    one_set = build_summary({**HEADER, "workspaces": ["/m/apartments/a.yaml"]}, PLANNERS, [])
    printed = report.printed_summary(one_set)
    assert printed.startswith("## All episodes\n") and "All sets pooled" not in printed and "## Set" not in printed


def test_printed_summary_of_one_planner_has_no_pairs(make_row: Callable[..., EpisodeRow]) -> None:
    rows = [make_row(planner="nf", episode=e, spl=0.5, decisions=2 if e == 0 else 9) for e in range(3)]
    text = report.printed_summary(build_summary({**HEADER, "workspaces": ["procedural:0"]}, ("nf",), rows))
    assert "Decided in phase 1: 1 of 3 episodes" in text and "## Phase 2 (2 episodes; 1 decided in phase 1 left out)" in text
    assert "Paired" not in text and text.count("| nf | ") == 2


def test_report_has_every_pair_pooled_in_phase2_and_per_set(summary: Summary, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("alcon.eval.figures.write_benchmark_figures", _no_figures)
    text = report.write_report(tmp_path, summary, []).read_text()
    pooled = "## Paired differences (same episodes)"
    phase2 = "### Paired differences in phase 2 (same episodes)"
    for heading in (pooled, phase2):
        assert line_of(text, "| a |", heading) == "| a | b | ΔSPL (a − b) | paired 95% CI | n |"
    # six pairs each; phase 2's oracle − alc = 0.5, 0.5, 0.2 -> +0.400
    after = text.splitlines()[text.splitlines().index(phase2):]
    assert sum(1 for line in after[:10] if line.startswith("| ") and "| a |" not in line) == 6
    assert line_of(text, "| oracle | alc |", phase2).startswith("| oracle | alc | +0.400 |")
    assert "## Phase 2 (3 episodes; 2 decided in phase 1 left out)" in text
    assert "### Phase 2 in `apartments` (1 episodes; 2 decided in phase 1 left out)" in text
    assert line_of(text, "| nf | rf |", "Paired differences in `buildings`, phase 2:").startswith("| nf | rf | +0.350 |")


def _no_figures(*args: object) -> list[tuple[str, str]]:
    raise ImportError("no figures in this test")
