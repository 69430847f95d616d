"""``alcon study`` and ``alcon calibrate`` (SPEC §11, §12, §4.1; issue "beyond").

* ``k-sweep``: one benchmark over K ~ U[k_min, k_max] with every planner and ALCON under each
  w_ALC rule; SPL per K bin (:func:`alcon.eval.figures.k_bins_m` of the run's K range: 0.5–1, 1–2,
  2–4, 4–6 m by default) with bootstrap CIs; w_ALC(K) of default ``alcon`` (the calibrated rule, or
  ``linear`` without a calibration) and of each rule of :data:`alcon.learning.fusion.RULES`, with the
  linear rule's K_max the run's k_max; default ALCON's curve and w_ALC(K) beside ALC's and ON's.
* ``prior-failure``: one benchmark per catastrophic-failure rate (default 0, 0.3, 0.6) on the
  same episodes' seeds; SPL against the rate with CIs, and each planner's loss relative to rate 0.
* ``drift``: one benchmark per drift model (``rigid``, ``mapped``: SPEC §4.12, §4.1) on the same
  episodes' seeds; SPL per planner under each, the paired ``mapped − rigid`` per planner (episodes
  pair by index: the models share targets and starts) and SPL per K bin under each.
* ``change``: one benchmark per change rate (default 0, 0.2, 0.4: SPEC §4.2) on the same seed;
  SPL per planner at each, the paired ``rate p − rate 0`` per planner and what changed (doors
  closed per episode, candidates blocked per multi-PVP episode).
* ``calibrate`` (:func:`calibrate`): σ_ON and σ_ALC(K) of :mod:`alcon.learning.calibration`, measured
  on procedural homes that no benchmark uses.

The studies write ``report.md`` and PNG figures into ``--out``; each benchmark keeps its own
``summary.json`` and ``episodes.sqlite`` below it, so a study can be resumed like a benchmark.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import multiprocessing
import time
import warnings
import zlib
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from alcon._io import atomic_write_text, ensure_writable_dir
from alcon.errors import AlconError
from alcon.eval.benchmark import BenchmarkConfig, run_benchmark, strict_json
from alcon.eval.figures import alcon_vs_k, band_ylim, k_bin_table, k_bins_m, save_png
from alcon.eval.metrics import paired_delta
from alcon.eval.report import pair_table, phase1_line, phase2_heading, planner_table, results_table
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig, episode_spec, run_episode
from alcon.eval.store import EpisodeStore
from alcon.eval.summary import PHASE2_SCOPE, Block, Summary, decided_in_phase1, set_names, workspace_set
from alcon.learning.calibration import Calibration, calibration_document, calibration_table, write_calibration
from alcon.learning.fusion import RULES, FusionConfig, ResolvedFusion, resolve_fusion
from alcon.planners.episode import Step
from alcon.sim.episodes import EpisodeConfig, PriorModel
from alcon.world.catalog import PROCEDURAL_PREFIX, procedural_names
from alcon.world.grid import UNKNOWN

FAILURE_RATES: tuple[float, ...] = (0.0, 0.3, 0.6)
DEFAULT_BENCHMARK_HOMES: int = 16
"""The benchmark's default procedural homes are 0 .. this − 1 (``alcon.cli``): calibration stays off them."""


def _rows(out: Path) -> list[EpisodeRow]:
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        return store.rows()
    finally:
        store.close()


def w_alc_curves(
    k_m: NDArray[np.float64], k_max_m: float = EpisodeConfig().k_max_m, calibration: Calibration | None = None
) -> dict[str, NDArray[np.float64]]:
    """w_ALC(K) of each rule of :data:`~alcon.learning.fusion.RULES` with ``k_max_m`` as the linear
    rule's K_max; the inverse-variance rule only with a calibration."""
    return {rule: np.asarray(FusionConfig(rule=rule, k_max_m=k_max_m).w_alc(k_m, calibration), dtype=float)
            for rule in RULES if rule != "inverse-variance" or calibration is not None}


def default_rule_label(resolved: ResolvedFusion) -> str:
    """``alcon`` and the rule it runs, e.g. ``alcon (calibrated inverse-variance)``."""
    if resolved.fallback:
        return "alcon (linear: no calibration)"
    return "alcon (calibrated inverse-variance)" if resolved.calibration is not None else f"alcon ({resolved.config.rule})"


def _w_alc_figure(path: Path, resolved: ResolvedFusion, k_max_m: float) -> None:
    """``w_alc.png``: default ALCON's w_ALC(K) beside each rule's, with ALC (w = 1) and ON (w = 0);
    ImportError without matplotlib."""
    from matplotlib.figure import Figure

    k = np.linspace(0.0, max(EpisodeConfig().k_max_m, k_max_m), 121)
    fig = Figure(figsize=(6.0, 3.8))
    ax = fig.add_subplot()
    ax.plot(k, np.asarray(resolved.w_alc(k)), color="black", linewidth=2.5, label=default_rule_label(resolved))
    for rule, w in w_alc_curves(k, k_max_m, resolved.calibration).items():
        ax.plot(k, w, linewidth=1.2, label=rule)
    ax.axhline(1.0, color="#C44E52", linestyle="--", linewidth=1, label="alc (w = 1)")
    ax.axhline(0.0, color="#4C72B0", linestyle="--", linewidth=1, label="on (w = 0)")
    ax.set_xlabel("K (m)")
    ax.set_ylabel("w_ALC")
    ax.set_ylim(-0.03, 1.05)
    cal = resolved.calibration
    note = f"σ_ON={cal.sigma_on_m:.2f} m, σ_ALC(K) calibrated" if cal is not None else "no calibration"
    ax.set_title(f"w_ALC(K) per rule\n{note}; linear K_max={k_max_m:g} m", fontsize=9)
    ax.legend(fontsize=7, frameon=False, loc="lower left")
    fig.tight_layout()
    save_png(fig, path)


def k_sweep(config: BenchmarkConfig) -> Path:
    """Run the K sweep; returns the path of its report.

    ``k_sweep.json`` holds the bins (``bins_m``), SPL per planner and bin (``spl``), w_ALC at the
    bin centres (``w_alc``: default ``alcon``'s and each rule's) and the calibration record of
    ``summary.json``. Default ALCON's SPL curve and its w_ALC(K) are drawn beside ALC's and ON's
    (``alcon_vs_k.png``).
    """
    out = ensure_writable_dir(config.out)
    summary = run_benchmark(replace(config, out=out / "benchmark"))
    rows = _rows(out / "benchmark")
    planners = list(config.planners)
    episode = config.run.episode
    bins = k_bins_m(episode.k_min_m, episode.k_max_m)
    table = k_bin_table(planners, rows, bins)
    p2 = summary["phase2"]
    lines = ["# alcon study k-sweep", "", results_table(summary), "", f"## {phase2_heading(p2, summary['decided_in_phase1'])}", "",
             phase1_line(summary), "", planner_table(p2["planners"]), "", "## SPL per K bin (95% bootstrap CI)", "",
             "| planner | " + " | ".join(f"K {lo:g}–{hi:g} m" for lo, hi in bins) + " |",
             "|---|" + "---|" * len(bins)]
    for p in planners:
        cells = [f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={int(c['n'])})" for c in table[p]]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    figures = ["benchmark/spl_vs_k.png"]
    resolved = resolve_fusion(FusionConfig(k_max_m=episode.k_max_m), warn=False)  # the benchmark has said it
    centres = np.array([(lo + hi) / 2 for lo, hi in bins])
    default_w = np.asarray(resolved.w_alc(centres), dtype=float)
    at = w_alc_curves(centres, episode.k_max_m, resolved.calibration)
    lines += ["", "## w_ALC at the bin centres", "", "| rule | " + " | ".join(f"K={c:g} m" for c in centres) + " |",
              "|---|" + "---|" * len(centres)]
    lines.append(f"| {default_rule_label(resolved)} | " + " | ".join(f"{v:.3f}" for v in default_w) + " |")
    lines += [f"| {rule} | " + " | ".join(f"{v:.3f}" for v in w) + " |" for rule, w in at.items()]
    cal = resolved.calibration
    if cal is not None:
        sigma_alc = np.asarray(cal.sigma_alc_m(centres), dtype=float)
        lines.append("| σ_ON (m) | " + " | ".join(f"{cal.sigma_on_m:.2f}" for _ in centres) + " |")
        lines.append("| σ_ALC(K) (m) | " + " | ".join(f"{v:.2f}" for v in sigma_alc) + " |")
        lines += ["", f"Calibration `{cal.source}` (sha256 {cal.sha256})."]
    record: dict[str, object] = {"bins_m": bins, "spl": table,
                                 "w_alc": {"k_m": centres.tolist(), "alcon": default_w.tolist(), **{r: w.tolist() for r, w in at.items()}},
                                 "calibration": summary["calibration"]}
    try:
        _w_alc_figure(out / "w_alc.png", resolved, episode.k_max_m)
        figures.append("w_alc.png")
        shown = [p for p in ("on", "alc", "alcon") if p in planners]
        if "alcon" in shown:
            k = np.linspace(bins[0][0], bins[-1][1], 121)
            alcon_vs_k(out / "alcon_vs_k.png", {p: table[p] for p in shown}, bins, k, np.asarray(resolved.w_alc(k), dtype=float),
                       default_rule_label(resolved))
            figures.append("alcon_vs_k.png")
    except ImportError:
        pass
    lines += [""] + [f"![{f}]({f})" for f in figures] + [""]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    atomic_write_text(out / "k_sweep.json", json.dumps(strict_json(record), indent=1, allow_nan=False) + "\n")
    return report


def prior_failure(config: BenchmarkConfig, rates: Sequence[float] = FAILURE_RATES) -> Path:
    """Run one benchmark per failure rate; returns the path of the study's report."""
    out = ensure_writable_dir(config.out)
    results: dict[float, Summary] = {}
    for rate in rates:
        run = replace(config.run, episode=replace(config.run.episode, prior_failure_rate=float(rate)))
        results[rate] = run_benchmark(replace(config, run=run, out=out / f"rate-{rate:g}"))
    planners = list(config.planners)
    lines = ["# alcon study prior-failure", "", "SPL (95% bootstrap CI) against the catastrophic prior-failure rate.", "",
             "| planner | " + " | ".join(f"rate {r:g}" for r in rates) + " | loss at the highest rate vs rate 0 |",
             "|---|" + "---|" * (len(rates) + 1)]
    for p in planners:
        cells = []
        for r in rates:
            s = results[r]["planners"][p]
            cells.append(f"{s['spl']:.3f} [{s['spl_ci95'][0]:.3f}, {s['spl_ci95'][1]:.3f}]")
        base, last = results[rates[0]]["planners"][p]["spl"], results[rates[-1]]["planners"][p]["spl"]
        loss = f"{(base - last) / base:+.1%}" if base else "n/a"
        lines.append(f"| {p} | " + " | ".join(cells) + f" | {loss} |")
    for r in rates:
        lines += ["", f"## rate {r:g}: paired differences", "", pair_table(results[r]["paired"])]
        p2 = results[r]["phase2"]
        lines += ["", f"### rate {r:g}: {phase2_heading(p2, results[r]['decided_in_phase1'])}", "",
                  planner_table(p2["planners"]), "", pair_table(p2["paired"])]
    try:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(5.5, 3.4))
        ax = fig.add_subplot()
        for p in planners:
            spl = [results[r]["planners"][p]["spl"] for r in rates]
            lo = [results[r]["planners"][p]["spl_ci95"][0] for r in rates]
            hi = [results[r]["planners"][p]["spl_ci95"][1] for r in rates]
            ax.plot(rates, spl, marker="o", label=p)
            ax.fill_between(rates, lo, hi, alpha=0.15)
        ax.set_xlabel("prior failure rate")
        ax.set_ylabel("SPL")
        ax.set_title("SPL against prior failure rate (95% bootstrap bands)", fontsize=9)
        ax.legend(fontsize=7, ncol=3, frameon=False)
        fig.tight_layout()
        save_png(fig, out / "spl_vs_failure.png")
        lines += ["", "![SPL against prior failure rate](spl_vs_failure.png)"]
    except ImportError:
        pass
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    return report


DRIFT_BASE: PriorModel = "rigid"
"""The reference of the drift study's paired differences: the paper table's model."""
DRIFT_OTHER: PriorModel = "mapped"
"""The model compared with it (SPEC §4.1)."""


def drift_pairs(planners: Sequence[str], base: Sequence[EpisodeRow], other: Sequence[EpisodeRow], scope: str = "") -> list[dict[str, Any]]:
    """Per planner, the paired SPL difference ``mapped − rigid`` over the episodes both models ran:
    ``{"planner", "a": "mapped", "b": "rigid", "delta_spl", "ci95", "n"}``.

    The models share every episode's target and start (:func:`alcon.sim.episodes.sample_episode`
    draws the rigid episode first), so an episode index names one pair; the bootstrap resamples
    episodes, one fixed stream per planner and ``scope``.
    """
    out: list[dict[str, Any]] = []
    for p in planners:
        a = {r.episode: r.spl for r in other if r.planner == p}
        b = {r.episode: r.spl for r in base if r.planner == p}
        common = sorted(set(a) & set(b))
        stream = np.random.default_rng(zlib.crc32("|".join(("drift", p, scope)).encode()))
        delta, (lo, hi) = paired_delta([a[e] for e in common], [b[e] for e in common], stream)
        out.append({"planner": p, "a": DRIFT_OTHER, "b": DRIFT_BASE, "delta_spl": delta, "ci95": [lo, hi], "n": len(common)})
    return out


def prior_facts(rows: Sequence[EpisodeRow]) -> dict[str, float | int | None]:
    """What one model told the planners, over its episodes (one row each, the first candidate's):
    ``episodes``, mean and range of K, mean |predicted − true PVP|, the share of episodes whose
    error lies within K, and the mean travel L (None without a route)."""
    first: dict[int, EpisodeRow] = {}
    for r in rows:
        first.setdefault(r.episode, r)
    mine = list(first.values())
    if not mine:
        return {"episodes": 0, "k_mean_m": None, "k_min_m": None, "k_max_m": None, "pvp_error_mean_m": None,
                "within_k": None, "travel_mean_m": None}
    k = np.array([r.k_m for r in mine], dtype=float)
    err = np.array([r.pvp_error_m for r in mine], dtype=float)
    travel = [r.travel_m for r in mine if r.travel_m is not None]
    return {"episodes": len(mine), "k_mean_m": float(k.mean()), "k_min_m": float(k.min()), "k_max_m": float(k.max()),
            "pvp_error_mean_m": float(err.mean()), "within_k": float(np.mean(err <= k)),
            "travel_mean_m": float(np.mean(travel)) if travel else None}


def drift_bins(episode: EpisodeConfig, rows: Sequence[EpisodeRow]) -> tuple[tuple[float, float], ...]:
    """:func:`~alcon.eval.figures.k_bins_m` over the run's K range widened to every row's K, the
    edges rounded outward to 0.1 m and 1 m [ours]: a mapped K is an honest 95% radius, not a draw
    from [k_min, k_max], and may fall outside it."""
    k = np.array([r.k_m for r in rows], dtype=float)
    if not len(k):
        return k_bins_m(episode.k_min_m, episode.k_max_m)
    return k_bins_m(min(episode.k_min_m, math.floor(float(k.min()) * 10.0) / 10.0), max(episode.k_max_m, float(math.ceil(k.max()))))


def _drift_table(planners: Sequence[str], blocks: dict[str, Block], pairs: Sequence[dict[str, Any]]) -> list[str]:
    """SPL under each model with its CI, and the paired ``mapped − rigid``, one line per planner."""
    lines = [f"| planner | SPL {DRIFT_BASE} [95% CI] | SPL {DRIFT_OTHER} [95% CI] | {DRIFT_OTHER} − {DRIFT_BASE} | paired 95% CI | n |",
             "|---|---|---|---|---|---|"]
    by = {d["planner"]: d for d in pairs}
    for p in planners:
        cells = []
        for model in (DRIFT_BASE, DRIFT_OTHER):
            s = blocks[model]["planners"][p]
            cells.append(f"{s['spl']:.3f} [{s['spl_ci95'][0]:.3f}, {s['spl_ci95'][1]:.3f}]")
        d = by[p]
        lo, hi = d["ci95"]
        lines.append(f"| {p} | " + " | ".join(cells) + f" | {d['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {d['n']} |")
    return lines


def _drift_figures(out: Path, planners: Sequence[str], summaries: dict[str, Summary],
                   tables: dict[str, dict[str, list[dict[str, float]]]], bins: Sequence[tuple[float, float]]) -> list[str]:
    """``spl_by_model.png`` (SPL per planner under each model, 95% CI whiskers) and
    ``spl_vs_k_by_model.png`` (SPL per K bin, rigid solid, mapped dashed); ImportError without matplotlib."""
    from matplotlib.figure import Figure

    colours = {DRIFT_BASE: "#4C72B0", DRIFT_OTHER: "#DD8452"}
    fig = Figure(figsize=(max(4.5, 1.0 * len(planners) + 2.0), 3.6))
    ax = fig.add_subplot()
    x = np.arange(len(planners))
    for g, model in enumerate((DRIFT_BASE, DRIFT_OTHER)):
        s = summaries[model]["planners"]
        spl = np.nan_to_num(np.array([s[p]["spl"] for p in planners], dtype=float))
        ci = np.array([[np.nan if v is None else v for v in s[p]["spl_ci95"]] for p in planners], dtype=float).reshape(-1, 2)
        err = np.nan_to_num(np.vstack([spl - ci[:, 0], ci[:, 1] - spl]).clip(min=0.0))
        ax.bar(x + (g - 0.5) * 0.38, spl, width=0.38, color=colours[model], label=model, yerr=err, capsize=3)
    ax.set_xticks(x, list(planners))
    ax.set_ylabel("SPL")
    ax.legend(fontsize=8, frameon=False)
    ax.set_title(f"SPL under the {DRIFT_BASE} and the {DRIFT_OTHER} prior\n(same episodes; 95% bootstrap CI)", fontsize=9)
    fig.tight_layout()
    save_png(fig, out / "spl_by_model.png")

    fig = Figure(figsize=(7.5, 3.8))
    ax = fig.add_subplot()
    xb = np.arange(len(bins))
    cmap = ["#4C72B0", "#DD8452", "#55A868", "#C44E52", "#8172B3", "#937860", "#DA8BC3", "#8C8C8C", "#CCB974", "#64B5CD"]
    bands: list[NDArray[np.float64]] = []
    for i, p in enumerate(planners):
        for model, style in ((DRIFT_BASE, "-"), (DRIFT_OTHER, "--")):
            cells = tables[model][p]
            mean = np.array([c["spl"] for c in cells], dtype=float)
            ax.plot(xb, mean, style, marker="o", color=cmap[i % len(cmap)], label=f"{p} ({model})", linewidth=1.4)
            bands.append(mean)
    counts = {m: [int(max((tables[m][p][j]["n"] for p in planners), default=0)) for j in range(len(bins))] for m in tables}
    ax.set_xticks(xb, [f"{lo:g}–{hi:g}\nn={counts[DRIFT_BASE][j]}/{counts[DRIFT_OTHER][j]}" for j, (lo, hi) in enumerate(bins)])
    ax.set_xlabel(f"prior uncertainty K (m); n = {DRIFT_BASE}/{DRIFT_OTHER} episodes")
    ax.set_ylabel("SPL")
    ax.set_ylim(*band_ylim(bands))
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(f"SPL per K bin: {DRIFT_BASE} solid, {DRIFT_OTHER} dashed", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.tight_layout()
    save_png(fig, out / "spl_vs_k_by_model.png")
    return ["spl_by_model.png", "spl_vs_k_by_model.png"]


def drift(config: BenchmarkConfig) -> Path:
    """Run the same episodes under the ``rigid`` and the ``mapped`` prior; returns the report's path.

    One benchmark per model (``rigid/``, ``mapped/`` below ``config.out``, each resumable), with
    the run's seed: both models draw the same targets and starts, so every planner's SPL is paired
    by episode. ``drift.json`` (strict JSON) holds per model the planners' SPL and CIs (pooled and
    phase 2) and what the planners were told (:func:`prior_facts`); the paired ``mapped − rigid``
    per planner (:func:`drift_pairs`) pooled, in phase 2 and per workspace set; and SPL per K bin
    (:func:`drift_bins`, :func:`~alcon.eval.figures.k_bin_table`) under each model. The run's own
    ``prior_model`` is ignored.
    """
    out = ensure_writable_dir(config.out)
    models = (DRIFT_BASE, DRIFT_OTHER)
    summaries: dict[str, Summary] = {}
    rows: dict[str, list[EpisodeRow]] = {}
    for model in models:
        run = replace(config.run, episode=replace(config.run.episode, prior_model=model))
        summaries[model] = run_benchmark(replace(config, run=run, out=out / model))
        rows[model] = _rows(out / model)
    planners = list(config.planners)
    episode = config.run.episode
    # Phase 1 is random frontiers, blind to the prior: the same episodes are decided in it under both models.
    early = decided_in_phase1(planners, rows[DRIFT_BASE] + rows[DRIFT_OTHER], episode.rf_decisions)
    late = {m: [r for r in rows[m] if r.episode not in early] for m in models}
    pooled = drift_pairs(planners, rows[DRIFT_BASE], rows[DRIFT_OTHER])
    phase2 = drift_pairs(planners, late[DRIFT_BASE], late[DRIFT_OTHER], scope=PHASE2_SCOPE)
    names = set_names(summaries[DRIFT_BASE]["workspaces"], rows[DRIFT_BASE] + rows[DRIFT_OTHER])
    sets = {s: drift_pairs(planners, [r for r in rows[DRIFT_BASE] if workspace_set(r.workspace) == s],
                           [r for r in rows[DRIFT_OTHER] if workspace_set(r.workspace) == s], scope=s)
            for s in names} if len(names) > 1 else {}
    bins = drift_bins(episode, rows[DRIFT_BASE] + rows[DRIFT_OTHER])
    tables: dict[str, dict[str, list[dict[str, float]]]] = {m: k_bin_table(planners, rows[m], bins) for m in models}
    facts = {m: prior_facts(rows[m]) for m in models}
    n_p2 = len({r.episode for m in models for r in late[m]})
    s0 = summaries[DRIFT_BASE]
    lines = ["# alcon study drift", "",
             f"The same {s0['episodes']} episodes (seed {s0['seed']}, {len(s0['workspaces'])} workspace(s)) under the `{DRIFT_BASE}` "
             f"prior (the truth moved as one block, K ~ U[{episode.k_min_m:g}, {episode.k_max_m:g}] m) and the `{DRIFT_OTHER}` "
             "prior (the map a SLAM front-end built along a drifting earlier route, K its 95% radius; SPEC §4.1). "
             "Both draw the same targets and starts, so each planner's SPL is paired by episode.", "",
             "## What the planners were told", "",
             "| model | episodes | K mean (m) | K range (m) | mean \\|predicted − true PVP\\| (m) | error ≤ K | mean travel L (m) |",
             "|---|---|---|---|---|---|---|"]

    def num(v: object, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    for m in models:
        f = facts[m]
        lines.append(f"| {m} | {f['episodes']} | {num(f['k_mean_m'], '.2f')} | {num(f['k_min_m'], '.2f')}–{num(f['k_max_m'], '.2f')} | "
                     f"{num(f['pvp_error_mean_m'], '.2f')} | {num(f['within_k'], '.3f')} | {num(f['travel_mean_m'], '.1f')} |")
    lines += ["", "## SPL per planner (95% bootstrap CI) and the paired difference", "",
              *_drift_table(planners, {m: summaries[m] for m in models}, pooled), "",
              f"## Phase 2 ({n_p2} episodes; {len(early)} decided in phase 1 left out)", "",
              *_drift_table(planners, {m: summaries[m]["phase2"] for m in models}, phase2), ""]
    for s, pairs in sets.items():
        lines += [f"## Set `{s}`", "", *_drift_table(planners, {m: summaries[m]["sets"][s] for m in models}, pairs), ""]
    lines += ["## SPL per K bin (95% bootstrap CI)", "", "An episode falls in the bin of its own model's K.", "",
              "| planner | model | " + " | ".join(f"K {lo:g}–{hi:g} m" for lo, hi in bins) + " |",
              "|---|---|" + "---|" * len(bins)]
    for p in planners:
        for m in models:
            cells = ["–" if not c["n"] else f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={int(c['n'])})" for c in tables[m][p]]
            lines.append(f"| {p} | {m} | " + " | ".join(cells) + " |")
    lines += ["", "Each model's full report: " + ", ".join(f"[{m}/report.md]({m}/report.md)" for m in models) + "."]
    try:
        figures = _drift_figures(out, planners, summaries, tables, bins)
        lines += [""] + [f"![{f}]({f})" for f in figures]
    except ImportError:
        pass
    record = {
        "seed": s0["seed"], "episodes": s0["episodes"], "workspaces": s0["workspaces"], "planners": planners,
        "models": {m: {"prior": facts[m],
                       "planners": {p: {k: summaries[m]["planners"][p][k] for k in ("n", "spl", "spl_ci95")} for p in planners},
                       "phase2": {p: {k: summaries[m]["phase2"]["planners"][p][k] for k in ("n", "spl", "spl_ci95")} for p in planners}}
                   for m in models},
        "decided_in_phase1": len(early),
        "paired": pooled,
        "phase2": {"episodes": n_p2, "paired": phase2},
        "sets": {s: {"paired": pairs} for s, pairs in sets.items()},
        "bins_m": bins,
        "spl_by_k": tables,
    }
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    atomic_write_text(out / "drift.json", json.dumps(strict_json(record), indent=1, allow_nan=False) + "\n")
    return report


CHANGE_RATES: tuple[float, ...] = (0.0, 0.2, 0.4)
"""The change study's default rates p (SPEC §4.2)."""


def rate_label(rate: float) -> str:
    """A change rate's name in the study's tables, JSON keys and folders: ``rate-0.2``."""
    return f"rate-{rate:g}"


def change_pairs(planners: Sequence[str], base: Sequence[EpisodeRow], other: Sequence[EpisodeRow], rate: float) -> list[dict[str, Any]]:
    """Per planner, the paired SPL difference ``rate p − rate 0`` over the episodes both rates ran:
    ``{"planner", "a", "b", "delta_spl", "ci95", "n"}``. The change is drawn after the episode, so
    the rates share every episode's target and start and an episode index names one pair; one fixed
    bootstrap stream per planner and rate."""
    out: list[dict[str, Any]] = []
    for p in planners:
        a = {r.episode: r.spl for r in other if r.planner == p}
        b = {r.episode: r.spl for r in base if r.planner == p}
        common = sorted(set(a) & set(b))
        stream = np.random.default_rng(zlib.crc32("|".join(("change", p, f"{rate:g}")).encode()))
        delta, (lo, hi) = paired_delta([a[e] for e in common], [b[e] for e in common], stream)
        out.append({"planner": p, "a": rate_label(rate), "b": rate_label(0.0), "delta_spl": delta, "ci95": [lo, hi], "n": len(common)})
    return out


def change_facts(rows: Sequence[EpisodeRow]) -> dict[str, float | int | None]:
    """What changed over one rate's episodes (one row each, the first planner's; the change is the
    episode's, not the planner's): ``episodes``, mean doors closed and objects moved per episode,
    the episodes with two or more candidates and their mean candidates blocked (None without any)."""
    first: dict[int, EpisodeRow] = {}
    for r in rows:
        first.setdefault(r.episode, r)
    mine = list(first.values())
    multi = [r.candidates_blocked for r in mine if r.n_targets >= 2]
    return {"episodes": len(mine),
            "doors_closed_mean": float(np.mean([r.doors_closed for r in mine])) if mine else None,
            "objects_moved_mean": float(np.mean([r.objects_moved for r in mine])) if mine else None,
            "multi_pvp_episodes": len(multi),
            "candidates_blocked_mean": float(np.mean(multi)) if multi else None}


def _change_figure(path: Path, planners: Sequence[str], rates: Sequence[float], summaries: dict[float, Summary]) -> None:
    """SPL per planner against the change rate, 95% bootstrap bands; ImportError without matplotlib."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 3.4))
    ax = fig.add_subplot()
    for p in planners:
        s = [summaries[r]["planners"][p] for r in rates]
        spl = np.array([x["spl"] for x in s], dtype=float)
        ci = np.array([[np.nan if v is None else v for v in x["spl_ci95"]] for x in s], dtype=float).reshape(-1, 2)
        ax.plot(rates, spl, marker="o", label=p)
        ax.fill_between(rates, ci[:, 0], ci[:, 1], alpha=0.15)
    ax.set_xticks(list(rates), [f"{r:g}" for r in rates])
    ax.set_xlabel("change rate p (doors closed, objects moved, candidates sealed)")
    ax.set_ylabel("SPL")
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("SPL against the change rate (same episodes; 95% bootstrap bands)", fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.tight_layout()
    save_png(fig, path)


def change(config: BenchmarkConfig, rates: Sequence[float] = CHANGE_RATES) -> Path:
    """Run the same episodes in worlds changed at each rate (SPEC §4.2); returns the report's path.

    One benchmark per rate (``rate-<p>/`` below ``config.out``, each resumable) with the run's
    seed: the change is drawn from its own stream after the episode, so every rate has the same
    targets, starts and priors, and each planner's SPL pairs by episode with rate 0's
    (:func:`change_pairs`; rate 0 is run even when not asked for). ``change.json`` (strict JSON)
    holds per rate the planners' SPL and CIs, what changed (:func:`change_facts`) and the pairs.
    The run's own change rate is ignored.
    """
    out = ensure_writable_dir(config.out)
    rates = sorted({0.0, *(float(r) for r in rates)})
    summaries: dict[float, Summary] = {}
    rows: dict[float, list[EpisodeRow]] = {}
    for rate in rates:
        episode = replace(config.run.episode, change=replace(config.run.episode.change, rate=rate))
        where = out / rate_label(rate)
        summaries[rate] = run_benchmark(replace(config, run=replace(config.run, episode=episode), out=where))
        rows[rate] = _rows(where)
    planners = list(config.planners)
    pairs = {r: change_pairs(planners, rows[0.0], rows[r], r) for r in rates if r != 0.0}
    facts = {r: change_facts(rows[r]) for r in rates}
    s0 = summaries[0.0]

    def num(v: object, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    lines = ["# alcon study change", "",
             f"The same {s0['episodes']} episodes (seed {s0['seed']}, {len(s0['workspaces'])} workspace(s)) in the world of "
             "the prior (rate 0) and in worlds changed since it at rate p: each door closes with probability p, a share p "
             "of the movable objects is moved or removed and each candidate is sealed off with probability p (SPEC §4.2). "
             "The prior always shows the old world; the targets and starts are the same at every rate, so each planner's "
             "SPL is paired by episode with rate 0.", "",
             "## What changed", "",
             "| rate | episodes | doors closed per episode | objects moved per episode | multi-PVP episodes | "
             "candidates blocked per multi-PVP episode |",
             "|---|---|---|---|---|---|"]
    for r in rates:
        f = facts[r]
        lines.append(f"| {r:g} | {f['episodes']} | {num(f['doors_closed_mean'], '.2f')} | {num(f['objects_moved_mean'], '.2f')} | "
                     f"{f['multi_pvp_episodes']} | {num(f['candidates_blocked_mean'], '.2f')} |")
    lines += ["", "## SPL per planner (95% bootstrap CI)", "",
              "| planner | " + " | ".join(f"rate {r:g}" for r in rates) + " |", "|---|" + "---|" * len(rates)]
    for p in planners:
        cells = [f"{summaries[r]['planners'][p]['spl']:.3f} [{summaries[r]['planners'][p]['spl_ci95'][0]:.3f}, "
                 f"{summaries[r]['planners'][p]['spl_ci95'][1]:.3f}]" for r in rates]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines += ["", "## Paired difference against rate 0", "",
              "| planner | rate | rate p − rate 0 | paired 95% CI | n |", "|---|---|---|---|---|"]
    for p in planners:
        for r, ds in pairs.items():
            d = next(x for x in ds if x["planner"] == p)
            lo, hi = d["ci95"]
            lines.append(f"| {p} | {r:g} | {d['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {d['n']} |")
    lines += ["", "Each rate's full report: " + ", ".join(f"[{rate_label(r)}/report.md]({rate_label(r)}/report.md)" for r in rates) + "."]
    try:
        _change_figure(out / "spl_vs_change.png", planners, rates, summaries)
        lines += ["", "![spl_vs_change.png](spl_vs_change.png)"]
    except ImportError:
        pass
    record = {
        "seed": s0["seed"], "episodes": s0["episodes"], "workspaces": s0["workspaces"], "planners": planners, "rates": rates,
        "by_rate": {rate_label(r): {"rate": r, "changed": facts[r],
                                    "planners": {p: {k: summaries[r]["planners"][p][k] for k in ("n", "spl", "spl_ci95")}
                                                 for p in planners}}
                    for r in rates},
        "paired": {rate_label(r): ds for r, ds in pairs.items()},
    }
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    atomic_write_text(out / "change.json", json.dumps(strict_json(record), indent=1, allow_nan=False) + "\n")
    return report


@dataclass(frozen=True)
class CalibrationConfig:
    """One ``alcon calibrate`` run: calibration episodes that no benchmark uses (SPEC §11) [ours]."""

    episodes: int = 400
    """Episodes to play; each gives the decisions of one driver run (about 3 minutes on 2 idle cores)."""
    homes: int = 32
    """Procedural homes the episodes are drawn from."""
    first_home: int = 1_000_000
    """Seed of the first home, far above the benchmark's default homes (0–15); never a shared map."""
    seed: int = 1_000_000
    """Seed of the episode draws (the stream ``[seed, episode]``, as in a benchmark)."""
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode protocol; its K range sets the K bins."""
    driver: str = "alcon:linear"
    """The planner that drives [ours]: ``alcon`` under the rule the calibrated one falls back to, so a
    calibration never depends on an earlier one. Its p_ON and p_ALC are the ``alcon`` planner's."""
    backend: str = "process"
    """``serial`` or ``process``."""
    workers: int = 2
    """Worker processes of the ``process`` backend."""
    progress: bool = True
    """Show a tqdm progress bar."""


SAMPLE_COLUMNS = ("k_m", "explored_m2", "on_dx_m", "on_dy_m", "alc_dx_m", "alc_dy_m")
"""One calibration sample per decision: its episode's K, the explored area, p_ON − PVP and p_ALC − PVP
(NaN without the point)."""


def _error_xy(point: tuple[float, float] | None, pvps_xy: NDArray[np.float64]) -> tuple[float, float]:
    """``point`` minus the nearest true PVP (m), or NaN without a point."""
    if point is None:
        return math.nan, math.nan
    d = np.asarray(point, dtype=float) - pvps_xy
    k = int(np.argmin((d * d).sum(axis=1)))
    return float(d[k, 0]), float(d[k, 1])


def calibration_job(run: RunConfig, episode: int, driver: str) -> tuple[int, NDArray[np.float64]]:
    """Play episode ``episode`` with ``driver``; its :data:`SAMPLE_COLUMNS` rows, one per decision after
    phase 1 that proposed p_ON or p_ALC (an approach to a detected object proposes neither)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = episode_spec(run, episode)
    if spec is None:
        return episode, np.zeros((0, len(SAMPLE_COLUMNS)))
    pvps = np.array([t.pvp_xy for t in spec.targets], dtype=float)
    k_m = min(t.k_m for t in spec.targets)  # the K that alcon's weight reads
    samples: list[list[float]] = []

    def trace(step: Step) -> None:
        if step.choice is None or step.decision.obs.decision < run.episode.rf_decisions:
            return
        points = step.choice.points_xy
        if "p_ON" not in points and "p_ALC" not in points:
            return
        explored_m2 = float(np.count_nonzero(step.decision.cells != UNKNOWN)) * step.decision.resolution_m**2
        samples.append([k_m, explored_m2, *_error_xy(points.get("p_ON"), pvps), *_error_xy(points.get("p_ALC"), pvps)])

    run_episode(run, spec, driver, trace)
    return episode, np.array(samples, dtype=float).reshape(-1, len(SAMPLE_COLUMNS))


def calibration_samples(config: CalibrationConfig) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Every episode's samples in episode order: ``(episode index per row, rows)``."""
    run = RunConfig(tuple(procedural_names(config.homes, config.first_home)), config.seed, config.episode)
    found: dict[int, NDArray[np.float64]] = {}
    with tqdm(total=config.episodes, desc="calibration", unit="ep", disable=not config.progress) as bar:
        if config.backend == "serial":
            for e in range(config.episodes):
                found[e] = calibration_job(run, e, config.driver)[1]
                bar.update(1)
        elif config.backend == "process":
            with ProcessPoolExecutor(max_workers=config.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = [pool.submit(calibration_job, run, e, config.driver) for e in range(config.episodes)]
                try:
                    for fut in as_completed(futures):
                        e, rows = fut.result()
                        found[e] = rows
                        bar.update(1)
                except BaseException:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
        else:
            raise AlconError(f"unknown backend '{config.backend}'; choose serial or process")
    order = sorted(found)
    episodes = np.concatenate([np.full(len(found[e]), e, dtype=np.int64) for e in order]) if order else np.zeros(0, np.int64)
    rows = np.concatenate([found[e] for e in order]) if order else np.zeros((0, len(SAMPLE_COLUMNS)))
    return episodes, rows


def calibrate(config: CalibrationConfig, out: Path) -> dict[str, Any]:
    """Measure σ_ON and σ_ALC(K) (:mod:`alcon.learning.calibration`) and write the file to ``out``;
    returns its content."""
    import alcon
    from alcon.learning.weights import read_sidecar

    if config.first_home < DEFAULT_BENCHMARK_HOMES:
        raise AlconError(f"calibration homes must not be the benchmark's procedural homes 0–{DEFAULT_BENCHMARK_HOMES - 1} "
                         f"(--first-home {config.first_home})")
    if config.episodes < 1 or config.homes < 1 or config.workers < 1:
        raise AlconError("--episodes, --homes and --workers must be >= 1")
    out = Path(out)
    if out.suffix != ".json":
        raise AlconError("calibration file must end in .json", source=out)
    ensure_writable_dir(out.parent)
    t0 = time.perf_counter()
    episodes, rows = calibration_samples(config)
    runtime_s = time.perf_counter() - t0
    ep = config.episode
    table = calibration_table(rows[:, 0], rows[:, 2:4], rows[:, 4:6], episodes, rows[:, 1], k_bins_m(ep.k_min_m, ep.k_max_m))
    provenance = {
        "alcon_version": alcon.__version__,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "driver": config.driver,
        "workspaces": {"first": f"{PROCEDURAL_PREFIX}{config.first_home}", "count": config.homes},
        "seed": config.seed,
        "episodes": config.episodes,
        "episodes_with_decisions": int(len(np.unique(episodes))),
        "k_range_m": [ep.k_min_m, ep.k_max_m],
        "rf_decisions": ep.rf_decisions,
        "budget": ep.budget,
        "models": {kind: {"sha256": read_sidecar(kind)["sha256"]} for kind in ("on", "alc")},
        "runtime_s": round(runtime_s, 1),
        "backend": config.backend,
        "workers": config.workers,
    }
    doc = calibration_document(table, provenance)
    write_calibration(out, doc)
    return doc
