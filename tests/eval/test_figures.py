"""The benchmark's figures and their K bins (SPEC §13, §11 "SPL-vs-K curve")."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from alcon.errors import AlconError
from alcon.eval import figures, report
from alcon.eval.figures import band_ylim, k_bin_table, k_bins_m
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import Summary, SummaryHeader, build_summary

K_M = (0.6, 0.9, 1.5, 3.0, 3.9, 5.0, 6.0, 0.3)
"""K of episodes 0..7; SPL is 0.2 (rf) or 0.5 (nf) plus 0.01 per episode."""


@pytest.fixture(scope="module")
def rows(make_row: Callable[..., EpisodeRow]) -> list[EpisodeRow]:
    return [
        make_row(episode=i, planner=p, k_m=k, spl=base + 0.01 * i, soft_spl=base + 0.01 * i)
        for p, base in (("rf", 0.2), ("nf", 0.5))
        for i, k in enumerate(K_M)
    ]


def header(k_range_m: tuple[float, float] = (0.5, 6.0), workspaces: Sequence[str] = ("procedural:0",)) -> SummaryHeader:
    return {
        "alcon_version": "0", "seed": 0, "episodes": 8, "budget": {"decisions": 60, "path_m": 150.0},
        "workspaces": list(workspaces), "k_range_m": list(k_range_m), "prior_failure_rate": 0.0, "n_targets": 1,
        "rf_decisions": 5, "furnish": {"enabled": True, "seed": 0}, "skipped_episodes": 0,
        "calibration": {"used_by": [], "file": "calibration.json", "sha256": None, "fallback": False, "problem": None},
        "oracles": [],
    }


def summary_of(rows: Sequence[EpisodeRow], k_range_m: tuple[float, float] = (0.5, 6.0)) -> Summary:
    return build_summary(header(k_range_m), ("rf", "nf"), rows)


@pytest.mark.parametrize(
    ("k_min_m", "k_max_m", "bins"),
    [
        (0.5, 6.0, ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))),  # the default: the paper's range
        (0.5, 10.0, ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 10.0))),
        (1.0, 10.0, ((1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 10.0))),  # 1 m is k_min, not an inner edge
        (0.9, 6.0, ((0.9, 2.0), (2.0, 4.0), (4.0, 6.0))),  # 0.9-1 is under half of 1-2: merged
        (0.5, 8.2, ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.2))),  # 8-8.2 is under half of 4-8: merged
        (3.0, 9.5, ((3.0, 8.0), (8.0, 9.5))),  # 3-4 merged into 4-8; then two bins are left, so 8-9.5 stays
        (0.0, 1.0, ((0.0, 1.0),)),
        (1.0, 2.0, ((1.0, 2.0),)),
        (2.0, 2.0, ((2.0, 2.0),)),  # a fixed K: one closed bin
    ],
)
def test_k_bins_follow_the_k_range(k_min_m: float, k_max_m: float, bins: tuple[tuple[float, float], ...]) -> None:
    assert k_bins_m(k_min_m, k_max_m) == bins


def test_k_bins_group_episodes_by_k(rows: list[EpisodeRow]) -> None:
    table = k_bin_table(("rf", "nf"), rows, k_bins_m(0.5, 6.0))
    assert [c["n"] for c in table["rf"]] == [2, 1, 2, 2]  # 0.3 m is outside; 6.0 m falls in the closed last bin
    assert [(c["lo_m"], c["hi_m"]) for c in table["nf"]] == [(0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0)]
    assert table["nf"][0]["spl"] == pytest.approx(0.505)  # episodes 0 and 1: 0.50, 0.51
    assert table["rf"][3]["spl"] == pytest.approx(0.255)  # episodes 5 and 6: 0.25, 0.26
    assert table["rf"][0]["ci_lo"] <= table["rf"][0]["spl"] <= table["rf"][0]["ci_hi"]


def test_k_bins_of_another_range_regroup_the_episodes(rows: list[EpisodeRow]) -> None:
    table = k_bin_table(("rf",), rows, k_bins_m(1.0, 10.0))
    # 1-2: 1.5; 2-4: 3.0, 3.9; 4-8: 5.0, 6.0; 8-10: none (a gap); 0.3, 0.6 and 0.9 are outside.
    assert [c["n"] for c in table["rf"]] == [1, 2, 2, 0]
    assert table["rf"][2]["spl"] == pytest.approx(0.255)
    assert np.isnan(table["rf"][3]["spl"]) and np.isnan(table["rf"][3]["ci_lo"])


def test_the_spl_axis_fits_the_bands() -> None:
    # Bands between 0.30 and 0.41 give an axis from 0.25 to 0.46; NaN (an empty bin) is ignored.
    lo, hi = band_ylim([np.array([0.30, np.nan]), np.array([0.41, 0.35])])
    assert (lo, hi) == (pytest.approx(0.25), pytest.approx(0.46))
    # Clipped to [0, 1.05]; nothing finite falls back to the whole range.
    assert band_ylim([np.array([0.02, 1.03])]) == (0.0, 1.05)
    assert band_ylim([np.array([np.nan])]) == (0.0, 1.05)


def test_benchmark_figures_are_written(tmp_path: Path, rows: list[EpisodeRow]) -> None:
    pytest.importorskip("matplotlib")
    written = figures.write_benchmark_figures(tmp_path, summary_of(rows), rows)
    assert [name for _, name in written] == ["spl_bar.png", "spl_vs_k.png"]
    for _, name in written:
        with Image.open(tmp_path / name) as im:
            assert im.format == "PNG" and im.size[0] > 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spl_bar.png", "spl_vs_k.png"]  # no temporary file left


def test_spl_vs_k_bins_come_from_the_summary_k_range(tmp_path: Path, rows: list[EpisodeRow], monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("matplotlib")
    seen = []

    def recording(planners, rows, bins):
        seen.append(tuple(bins))
        return k_bin_table(planners, rows, bins)

    monkeypatch.setattr(figures, "k_bin_table", recording)
    figures.spl_vs_k(tmp_path, summary_of(rows, (1.0, 10.0)), rows)
    figures.spl_vs_k(tmp_path, summary_of(rows), rows)
    assert seen == [((1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 10.0)), ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))]


def test_save_png_writes_a_figure_atomically(tmp_path: Path) -> None:
    mpl = pytest.importorskip("matplotlib.figure")
    fig = mpl.Figure(figsize=(2.0, 1.0))
    fig.add_subplot().plot([0, 1], [1, 0])
    figures.save_png(fig, tmp_path / "f.png")
    with Image.open(tmp_path / "f.png") as im:
        assert im.format == "PNG" and im.size == (240, 120)  # 2 x 1 inches at 120 dpi
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_figures_without_matplotlib_raise_import_error_for_the_report(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, rows: list[EpisodeRow]
) -> None:
    def missing(module: str, extra: str) -> None:
        raise AlconError(f"this feature needs the optional dependency '{module}'; install it with: pip install 'alcon[{extra}]'")

    monkeypatch.setattr(figures, "require", missing)
    summary = summary_of(rows)
    with pytest.raises(ImportError, match=r"alcon\[viz\]"):
        figures.write_benchmark_figures(tmp_path, summary, rows)
    text = report.write_report(tmp_path, summary, rows).read_text()
    assert "png" not in text and "| rf |" in text
    assert list(tmp_path.iterdir()) == [tmp_path / "report.md"]


def test_alcon_beside_alc_and_on_is_drawn(tmp_path: Path, make_row: Callable[..., EpisodeRow]) -> None:
    pytest.importorskip("matplotlib")
    rows = [make_row(episode=i, planner=p, k_m=k, spl=s) for p, s in (("on", 0.3), ("alc", 0.4), ("alcon", 0.42))
            for i, k in enumerate(K_M)]
    bins = k_bins_m(0.5, 6.0)
    k = np.linspace(0.5, 6.0, 12)
    path = figures.alcon_vs_k(tmp_path / "a.png", k_bin_table(("on", "alc", "alcon"), rows, bins), bins, k, 1.0 - k / 12.0, "alcon")
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (720, 624)  # 6 x 5.2 inches at 120 dpi
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_the_report_has_a_block_per_workspace_set(tmp_path: Path, make_row: Callable[..., EpisodeRow]) -> None:
    maps = ["/m/apartments/a.yaml", "/m/apartments/b.yaml", "/m/buildings/c.yaml"]
    rows = [make_row(episode=i, planner=p, workspace=w, spl=s) for i, w in enumerate(maps) for p, s in (("rf", 0.2 + 0.1 * i), ("nf", 0.5))]
    summary = build_summary(header(workspaces=maps), ("rf", "nf"), rows)
    blocks = report.set_blocks(summary)
    assert blocks[0] == "## Set `apartments` (2 episodes, 0 decided in phase 1)"
    text = "\n".join(blocks)
    # apartments: rf 0.2, 0.3 -> 0.250; buildings: rf 0.4; nf − rf 0.25 and 0.1
    assert "| rf | 2 | 0.250 |" in text and "| rf | 1 | 0.400 |" in text
    assert "| nf | rf | +0.250 |" in text and "| nf | rf | +0.100 |" in text
    assert "### Phase 2 in `buildings` (1 episodes; 0 decided in phase 1 left out)" in text
    written = report.write_report(tmp_path, summary, rows).read_text()
    assert "## Results (all sets pooled)" in written and "## Set `buildings` (1 episodes, 0 decided in phase 1)" in written
    apartments = [r for r in rows if "apartments" in r.workspace]
    assert report.set_blocks(build_summary(header(workspaces=maps[:2]), ("rf", "nf"), apartments)) == []  # one set: the pooled block
