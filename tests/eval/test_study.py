"""``alcon study``: the K sweep, the prior-failure, the drift and the change study on a small run (SPEC §11, §12, §4.1, §4.2)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
from alcon.eval.runner import RunConfig
from alcon.eval.store import EpisodeStore
from alcon.eval.study import (
    change,
    change_facts,
    change_pairs,
    drift,
    drift_bins,
    drift_pairs,
    k_sweep,
    prior_facts,
    prior_failure,
    w_alc_curves,
)
from alcon.learning.calibration import Calibration, CalibrationBin
from alcon.learning.fusion import RULES
from alcon.sim.episodes import EpisodeConfig

HOMES = ("procedural:0", "procedural:1")
PLANNERS = ("rf", "nf")
BINS_TITLE = "## SPL per K bin (95% bootstrap CI)"


def config(out: Path, episodes: int, **episode: float) -> BenchmarkConfig:
    return BenchmarkConfig(RunConfig(HOMES, 0, EpisodeConfig(**episode)), PLANNERS, episodes, out, progress=False)


def row_line(text: str, name: str, after: str = "") -> str:
    """The first table line of ``name`` below the line ``after`` (from the top when empty)."""
    lines = text.splitlines()
    start = lines.index(after) if after else 0
    return next(line for line in lines[start:] if line.startswith(f"| {name} |"))


def test_w_alc_curves_are_the_fusion_rules_and_follow_k_max() -> None:
    k = np.array([0.0, 3.0, 6.0])
    at6 = w_alc_curves(k, k_max_m=6.0)
    at10 = w_alc_curves(k, k_max_m=10.0)
    assert list(at6) == [r for r in RULES if r != "inverse-variance"]  # no calibration, no calibrated curve
    # linear: 1 - K/K_max, by hand.
    assert at6["linear"] == pytest.approx([1.0, 0.5, 0.0])
    assert at10["linear"] == pytest.approx([1.0, 0.7, 0.4])
    for w in (at6, at10):
        assert w["exp"] == pytest.approx([1.0, math.exp(-1.5), math.exp(-3.0)])
    # σ_ON = 1 m, no excess at K = 2 m: σ²_ALC = K²/4, w = 1 / (1 + K²/4)
    cal = Calibration(1.0, (CalibrationBin(1.0, 3.0, 50, 2.0, 1.0, 1.0, 0.0),), "0" * 64, "hand", {})
    assert list(w_alc_curves(k, 6.0, cal)) == list(RULES)
    assert w_alc_curves(k, 6.0, cal)["inverse-variance"] == pytest.approx([1.0, 1 / 3.25, 0.1])


@pytest.mark.slow
def test_k_sweep_bins_a_non_default_k_range(tmp_path: Path) -> None:
    report = k_sweep(config(tmp_path / "k", 3, k_min_m=1.0, k_max_m=10.0))
    assert report == tmp_path / "k" / "report.md"
    text = report.read_text()
    assert "| planner | K 1–2 m | K 2–4 m | K 4–8 m | K 8–10 m |" in text
    def refuse(token: str) -> float:
        raise AssertionError(f"k_sweep.json holds {token}: not strict JSON")

    # 3 episodes in 4 bins: some bin is empty, and its mean and CI are null, not NaN.
    record = json.loads((tmp_path / "k" / "k_sweep.json").read_text(), parse_constant=refuse)
    assert record["bins_m"] == [[1.0, 2.0], [2.0, 4.0], [4.0, 8.0], [8.0, 10.0]]
    assert any(c["spl"] is None for p in PLANNERS for c in record["spl"][p])
    store = EpisodeStore(tmp_path / "k" / "benchmark" / "episodes.sqlite")
    try:
        rows = store.rows()
    finally:
        store.close()
    assert len(rows) == 3 * len(PLANNERS)
    for p in PLANNERS:
        cells = record["spl"][p]
        assert sum(c["n"] for c in cells) == 3  # every K of U[1, 10] falls in one bin
        for c in cells:
            mine = [r.spl for r in rows if r.planner == p and c["lo_m"] <= r.k_m and (r.k_m < c["hi_m"] or c["hi_m"] == 10.0)]
            assert c["n"] == len(mine)
            if mine:
                assert c["spl"] == pytest.approx(float(np.mean(mine)))
                assert f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={len(mine)})" in row_line(text, p, BINS_TITLE)
    summary = json.loads((tmp_path / "k" / "benchmark" / "summary.json").read_text())
    assert summary["k_range_m"] == [1.0, 10.0]
    assert f"| {summary['planners']['nf']['spl']:.3f} |" in row_line(text, "nf")
    phase2 = f"## Phase 2 ({summary['phase2']['episodes']} episodes; {summary['decided_in_phase1']} decided in phase 1 left out)"
    assert f"| {summary['phase2']['planners']['nf']['spl']:.3f} |" in row_line(text, "nf", phase2)
    # w_ALC at the bin centres 1.5, 3, 6 and 9 m: the linear rule with K_max = 10 m is 1 - K/10.
    assert record["w_alc"]["k_m"] == [1.5, 3.0, 6.0, 9.0]
    assert record["w_alc"]["linear"] == pytest.approx([0.85, 0.7, 0.4, 0.1])
    assert record["w_alc"]["exp"] == pytest.approx([math.exp(-k / 2) for k in (1.5, 3.0, 6.0, 9.0)])
    assert "| linear | 0.850 | 0.700 | 0.400 | 0.100 |" in text
    assert "| rule | K=1.5 m | K=3 m | K=6 m | K=9 m |" in text
    # default alcon is the calibrated rule: its weights are the inverse-variance ones, listed first
    assert record["w_alc"]["alcon"] == pytest.approx(record["w_alc"]["inverse-variance"])
    assert row_line(text, "alcon (calibrated inverse-variance)", "## w_ALC at the bin centres")
    assert record["calibration"]["used_by"] == [] and record["calibration"]["sha256"] is not None
    pytest.importorskip("matplotlib")
    assert (tmp_path / "k" / "w_alc.png").is_file() and "![w_alc.png](w_alc.png)" in text
    assert (tmp_path / "k" / "benchmark" / "spl_vs_k.png").is_file()
    assert not (tmp_path / "k" / "alcon_vs_k.png").exists()  # alcon was not run


@pytest.mark.slow
def test_prior_failure_reports_each_rate_from_its_benchmark(tmp_path: Path) -> None:
    report = prior_failure(config(tmp_path / "f", 2), rates=(0.0, 0.5))
    text = report.read_text()
    assert "| planner | rate 0 | rate 0.5 | loss at the highest rate vs rate 0 |" in text
    summaries = {r: json.loads((tmp_path / "f" / f"rate-{r:g}" / "summary.json").read_text()) for r in (0.0, 0.5)}
    assert [s["prior_failure_rate"] for s in summaries.values()] == [0.0, 0.5]
    for p in PLANNERS:
        line = row_line(text, p)
        for s in summaries.values():
            mine = s["planners"][p]
            assert mine["n"] == 2
            assert f"{mine['spl']:.3f} [{mine['spl_ci95'][0]:.3f}, {mine['spl_ci95'][1]:.3f}]" in line
        first, last = summaries[0.0]["planners"][p]["spl"], summaries[0.5]["planners"][p]["spl"]
        assert line.endswith(f"| {(first - last) / first:+.1%} |" if first else "| n/a |")
    for r in ("0", "0.5"):
        assert f"## rate {r}: paired differences" in text
    (delta,) = [p for p in summaries[0.5]["paired"] if (p["a"], p["b"]) == ("nf", "rf")]
    assert f"| nf | rf | {delta['delta_spl']:+.3f} | [{delta['ci95'][0]:+.3f}, {delta['ci95'][1]:+.3f}] | 2 |" in text
    p2 = summaries[0.5]["phase2"]
    assert f"### rate 0.5: Phase 2 ({p2['episodes']} episodes; {summaries[0.5]['decided_in_phase1']} decided in phase 1 left out)" in text
    # The same episodes' seeds at every rate: starts, targets, PVPs and K agree; only the predictions may differ.
    starts = {}
    for r in (0.0, 0.5):
        store = EpisodeStore(tmp_path / "f" / f"rate-{r:g}" / "episodes.sqlite")
        try:
            starts[r] = [(x.episode, x.planner, x.workspace, x.start_x, x.start_y, x.target_id, x.pvp_x, x.k_m) for x in store.rows()]
        finally:
            store.close()
    assert starts[0.0] == starts[0.5]


def test_drift_pairs_are_mapped_minus_rigid_per_planner_on_common_episodes(make_row) -> None:
    rigid = [make_row(episode=e, planner=p, spl=s) for e, p, s in [(0, "rf", 0.5), (1, "rf", 0.2), (2, "rf", 0.9), (0, "nf", 0.4)]]
    mapped = [make_row(episode=e, planner=p, spl=s, prior_model="mapped")
              for e, p, s in [(0, "rf", 0.3), (1, "rf", 0.2), (0, "nf", 0.4), (1, "nf", 1.0)]]
    rf, nf = drift_pairs(["rf", "nf"], rigid, mapped)
    # rf: episodes 0 and 1 in both, (0.3 - 0.5 + 0.2 - 0.2) / 2 = -0.1; episode 2 has no mapped row
    assert (rf["planner"], rf["a"], rf["b"], rf["n"]) == ("rf", "mapped", "rigid", 2)
    assert rf["delta_spl"] == pytest.approx(-0.1)
    assert rf["ci95"][0] == pytest.approx(-0.2) and rf["ci95"][1] == pytest.approx(0.0)  # the resampled means of {-0.2, 0}
    # nf: only episode 0 in both, a tie
    assert (nf["n"], nf["delta_spl"], nf["ci95"]) == (1, 0.0, [0.0, 0.0])


def test_drift_bins_widen_the_k_range_to_every_rows_k(make_row) -> None:
    rows = [make_row(k_m=k) for k in (0.7, 3.0, 11.2)]
    # 11.2 m widens the top to 12 m: 0.5, 1, 2, 4, 8 and 12
    assert drift_bins(EpisodeConfig(), rows) == ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 12.0))
    assert drift_bins(EpisodeConfig(), rows[:2]) == ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))
    # 0.34 m widens the bottom to 0.3 m; the first bin 0.3–1 m is no sliver
    assert drift_bins(EpisodeConfig(), [make_row(k_m=0.34)]) == ((0.3, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))
    assert drift_bins(EpisodeConfig(), []) == ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))


def test_prior_facts_count_each_episode_once(make_row) -> None:
    rows = [make_row(episode=0, k_m=2.0, pvp_error_m=3.0, travel_m=40.0),
            make_row(episode=0, planner="nf", k_m=2.0, pvp_error_m=3.0, travel_m=40.0),
            make_row(episode=1, k_m=4.0, pvp_error_m=1.0, travel_m=100.0)]
    facts = prior_facts(rows)
    assert facts == {"episodes": 2, "k_mean_m": 3.0, "k_min_m": 2.0, "k_max_m": 4.0, "pvp_error_mean_m": 2.0,
                     "within_k": 0.5, "travel_mean_m": 70.0}
    assert prior_facts([make_row()])["travel_mean_m"] is None


@pytest.mark.slow
def test_drift_runs_both_models_on_the_same_episodes(tmp_path: Path) -> None:
    report = drift(config(tmp_path / "d", 3))
    assert report == tmp_path / "d" / "report.md"
    text = report.read_text()
    rows = {}
    for model in ("rigid", "mapped"):
        store = EpisodeStore(tmp_path / "d" / model / "episodes.sqlite")
        try:
            rows[model] = store.rows()
        finally:
            store.close()
        assert {r.prior_model for r in rows[model]} == {model}
    # The same targets and starts: the mapped model only re-tells K and the predicted PVP.
    def where(r):
        return (r.episode, r.planner, r.workspace, r.start_x, r.start_y, r.target_id, r.pvp_x, r.pvp_y, r.shortest_m)

    assert [where(r) for r in rows["rigid"]] == [where(r) for r in rows["mapped"]]
    assert all(r.travel_m is None for r in rows["rigid"]) and all(r.travel_m is not None for r in rows["mapped"])
    # rf and nf never read the prior: their episodes are the same under both models, row for row.
    def outcome(r):
        return (r.episode, r.planner, r.success, r.spl, r.path_m, r.decisions)

    assert [outcome(r) for r in rows["rigid"]] == [outcome(r) for r in rows["mapped"]]

    def refuse(token: str) -> float:
        raise AssertionError(f"drift.json holds {token}: not strict JSON")

    record = json.loads((tmp_path / "d" / "drift.json").read_text(), parse_constant=refuse)
    assert list(record["models"]) == ["rigid", "mapped"]
    for p in PLANNERS:
        rigid, mapped = (record["models"][m]["planners"][p] for m in ("rigid", "mapped"))
        assert rigid == mapped and rigid["n"] == 3
        assert rigid["spl"] == pytest.approx(np.mean([r.spl for r in rows["rigid"] if r.planner == p]))
        s = f"{rigid['spl']:.3f} [{rigid['spl_ci95'][0]:.3f}, {rigid['spl_ci95'][1]:.3f}]"
        assert row_line(text, p).startswith(f"| {p} | {s} | {s} | +0.000 | [+0.000, +0.000] | 3 |")
    assert [(d["planner"], d["a"], d["b"], d["delta_spl"], d["ci95"], d["n"]) for d in record["paired"]] == [
        (p, "mapped", "rigid", 0.0, [0.0, 0.0], 3) for p in PLANNERS]
    assert record["phase2"]["episodes"] + record["decided_in_phase1"] == 3
    facts = {m: record["models"][m]["prior"] for m in ("rigid", "mapped")}
    assert facts["rigid"]["within_k"] == 1.0 and facts["rigid"]["travel_mean_m"] is None  # |e| <= K by construction
    assert 30.0 <= facts["mapped"]["travel_mean_m"] <= 151.0
    assert facts["mapped"]["k_mean_m"] == pytest.approx(np.mean([r.k_m for r in rows["mapped"] if r.planner == "rf"]))
    # K bins: every episode in one bin of its own model's K.
    assert record["bins_m"][0][0] <= min(r.k_m for m in rows for r in rows[m])
    assert record["bins_m"][-1][1] >= max(r.k_m for m in rows for r in rows[m])
    for m in ("rigid", "mapped"):
        cells = record["spl_by_k"][m]["nf"]
        assert sum(c["n"] for c in cells) == 3
        line = next(x for x in text.splitlines() if x.startswith(f"| nf | {m} |"))
        assert line == f"| nf | {m} | " + " | ".join(
            "–" if not c["n"] else f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={int(c['n'])})" for c in cells) + " |"
    pytest.importorskip("matplotlib")
    assert (tmp_path / "d" / "spl_by_model.png").is_file() and "![spl_by_model.png](spl_by_model.png)" in text
    assert (tmp_path / "d" / "spl_vs_k_by_model.png").is_file()


def test_change_pairs_are_rate_minus_rate_zero_on_common_episodes(make_row) -> None:
    base = [make_row(episode=e, planner="rf", spl=s) for e, s in [(0, 0.8), (1, 0.4), (2, 0.6)]]
    changed = [make_row(episode=e, planner="rf", spl=s) for e, s in [(0, 0.5), (1, 0.4)]]
    (rf,) = change_pairs(["rf"], base, changed, 0.4)
    # episodes 0 and 1: (0.5 - 0.8 + 0.4 - 0.4) / 2 = -0.15; episode 2 has no changed row
    assert (rf["planner"], rf["a"], rf["b"], rf["n"]) == ("rf", "rate-0.4", "rate-0", 2)
    assert rf["delta_spl"] == pytest.approx(-0.15)
    assert rf["ci95"][0] == pytest.approx(-0.3) and rf["ci95"][1] == pytest.approx(0.0)


def test_change_facts_count_each_episode_once_and_blocked_per_multi_pvp_episode(make_row) -> None:
    rows = [make_row(episode=0, planner="rf", n_targets=2, doors_closed=3, objects_moved=4, candidates_blocked=1),
            make_row(episode=0, planner="nf", n_targets=2, doors_closed=3, objects_moved=4, candidates_blocked=1),
            make_row(episode=1, planner="rf", n_targets=1, doors_closed=1, objects_moved=0, candidates_blocked=0),
            make_row(episode=2, planner="rf", n_targets=3, doors_closed=2, objects_moved=2, candidates_blocked=0)]
    assert change_facts(rows) == {"episodes": 3, "doors_closed_mean": 2.0, "objects_moved_mean": 2.0,
                                  "multi_pvp_episodes": 2, "candidates_blocked_mean": 0.5}
    assert change_facts(rows[2:3])["candidates_blocked_mean"] is None
    assert change_facts([])["doors_closed_mean"] is None


@pytest.mark.slow
def test_change_runs_every_rate_on_the_same_episodes_and_rate_zero_is_a_plain_benchmark(tmp_path: Path) -> None:
    report = change(config(tmp_path / "c", 2, n_targets=2))
    assert report == tmp_path / "c" / "report.md"
    text = report.read_text()
    rows = {r: EpisodeStore(tmp_path / "c" / f"rate-{r:g}" / "episodes.sqlite") for r in (0.0, 0.2, 0.4)}
    try:
        got = {r: s.rows() for r, s in rows.items()}
    finally:
        for s in rows.values():
            s.close()
    run_benchmark(config(tmp_path / "plain", 2, n_targets=2))
    plain = EpisodeStore(tmp_path / "plain" / "episodes.sqlite")
    try:
        reference = plain.rows()
    finally:
        plain.close()

    def timeless(r):
        return replace(r, decision_ms_median=0.0)

    assert [timeless(r) for r in got[0.0]] == [timeless(r) for r in reference]
    assert all((r.doors_closed, r.objects_moved, r.candidates_blocked) == (0, 0, 0) for r in got[0.0])

    def where(r):
        return (r.episode, r.planner, r.workspace, r.start_x, r.start_y, r.target_id, r.pvp_x, r.k_m)

    assert [where(r) for r in got[0.0]] == [where(r) for r in got[0.2]] == [where(r) for r in got[0.4]]
    assert sum(r.doors_closed + r.objects_moved for r in got[0.4]) > 0

    def refuse(token: str) -> float:
        raise AssertionError(f"change.json holds {token}: not strict JSON")

    record = json.loads((tmp_path / "c" / "change.json").read_text(), parse_constant=refuse)
    assert record["rates"] == [0.0, 0.2, 0.4] and list(record["by_rate"]) == ["rate-0", "rate-0.2", "rate-0.4"]
    assert "| planner | rate 0 | rate 0.2 | rate 0.4 |" in text
    for r in (0.0, 0.2, 0.4):
        facts = record["by_rate"][f"rate-{r:g}"]["changed"]
        assert facts == change_facts(got[r])
        assert facts["multi_pvp_episodes"] == 2
        line = row_line(text, f"{r:g}")
        assert line == (f"| {r:g} | 2 | {facts['doors_closed_mean']:.2f} | {facts['objects_moved_mean']:.2f} | 2 | "
                        f"{facts['candidates_blocked_mean']:.2f} |")
        for p in PLANNERS:
            mine = record["by_rate"][f"rate-{r:g}"]["planners"][p]
            assert mine["spl"] == pytest.approx(np.mean([x.spl for x in got[r] if x.planner == p]))
            s = f"{mine['spl']:.3f} [{mine['spl_ci95'][0]:.3f}, {mine['spl_ci95'][1]:.3f}]"
            assert s in row_line(text, p, "## SPL per planner (95% bootstrap CI)")
    for r in (0.2, 0.4):
        for d in record["paired"][f"rate-{r:g}"]:
            assert (d["a"], d["b"], d["n"]) == (f"rate-{r:g}", "rate-0", 2)
            lo, hi = d["ci95"]
            assert f"| {d['planner']} | {r:g} | {d['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | 2 |" in text
    pytest.importorskip("matplotlib")
    assert (tmp_path / "c" / "spl_vs_change.png").is_file() and "![spl_vs_change.png](spl_vs_change.png)" in text
