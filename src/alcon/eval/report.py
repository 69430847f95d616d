"""``report.md`` and the printed summary: the results table, the step budget and the paired deltas,
pooled, on the episodes not decided in phase 1 ("phase 2", SPEC §5) and per workspace set (SPEC §13).

``report.md`` gives every pair (:func:`pair_table`); the printed summary (:func:`printed_summary`)
compares each planner with two references only (:func:`reference_table`): the best planner that
is not an oracle, and ``rf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from alcon._io import atomic_write_text
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import Block, PairedSummary, PlannerSummary, Summary, find_pair

BASELINE = "rf"
"""The second reference of the printed comparison: phase 1's planner, the floor (SPEC §7)."""


def planner_table(planners: Mapping[str, PlannerSummary]) -> str:
    """A Markdown table of every planner's metrics."""
    lines = [
        "| planner | n | SPL | SPL 95% CI | success | SoftSPL | DTG (m) | path (m) | decisions | decision ms (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in planners.items():
        lo, hi = s["spl_ci95"]
        lines.append(
            f"| {name} | {s['n']} | {s['spl']:.3f} | [{lo:.3f}, {hi:.3f}] | {s['success_rate']:.3f} | "
            f"{s['soft_spl']:.3f} | {s['dtg_m']:.2f} | {s['path_m']:.1f} | {s['decisions']:.1f} | {s['decision_ms_median']:.2f} |"
        )
    return "\n".join(lines)


def pair_table(paired: Sequence[PairedSummary]) -> str:
    """A Markdown table of every pair's paired SPL difference, one row per record (a, b)."""
    lines = ["| a | b | ΔSPL (a − b) | paired 95% CI | n |", "|---|---|---|---|---|"]
    for p in paired:
        lo, hi = p["ci95"]
        lines.append(f"| {p['a']} | {p['b']} | {p['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {p['n']} |")
    return "\n".join(lines)


def best_planner(summary: Summary) -> str | None:
    """The planner with the highest pooled SPL that is not an oracle (the first on a tie); None
    when every planner is an oracle or has no episode."""
    oracles = set(summary.get("oracles", []))
    spl = {p: s["spl"] for p, s in summary["planners"].items() if p not in oracles and math.isfinite(s["spl"])}
    return max(spl, key=lambda p: spl[p]) if spl else None


def references(summary: Summary) -> list[str]:
    """The printed comparison's references: :func:`best_planner` and :data:`BASELINE`, as run."""
    return list(dict.fromkeys(r for r in (best_planner(summary), BASELINE) if r is not None and r in summary["planners"]))


def reference_table(block: Block, refs: Sequence[str]) -> str | None:
    """Each planner of ``block`` minus each reference of ``refs``: ΔSPL, paired 95% CI and n (a dash
    for the reference itself); None without a reference or a second planner."""
    if not refs or len(block["planners"]) < 2:
        return None
    head = "| planner |" + "".join(f" − {r} | paired 95% CI | n |" for r in refs)
    lines = [head, "|---|" + "---|---|---|" * len(refs)]
    for name in block["planners"]:
        cells = []
        for r in refs:
            p = find_pair(block["paired"], name, r)
            if p is None:
                cells.append(" — | | |")
            else:
                lo, hi = p["ci95"]
                cells.append(f" {p['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {p['n']} |")
        lines.append(f"| {name} |" + "".join(cells))
    return "\n".join(lines)


def results_table(summary: Summary) -> str:
    """The pooled :func:`planner_table`."""
    return planner_table(summary["planners"])


def paired_table(summary: Summary) -> str:
    """The pooled :func:`pair_table`."""
    return pair_table(summary["paired"])


def phase1_line(summary: Summary) -> str:
    """How many episodes were decided in phase 1, and what that means."""
    s = summary["rf_decisions"]
    ran = summary["phase2"]["episodes"] + summary["decided_in_phase1"]
    return (f"Decided in phase 1: {summary['decided_in_phase1']} of {ran} episodes (every planner recognised the target "
            f"within the first {s} decisions, which are random and the same for every planner); phase 2 is the other "
            f"{summary['phase2']['episodes']}.")


def phase2_heading(block: Block, decided: int, where: str = "") -> str:
    """``Phase 2[ in <where>] (N episodes; M decided in phase 1 left out)``."""
    return f"Phase 2{where} ({block['episodes']} episodes; {decided} decided in phase 1 left out)"


def set_heading(name: str, block: Block, decided: int) -> str:
    """``Set `name` (N episodes, M decided in phase 1)``."""
    return f"Set `{name}` ({block['episodes']} episodes, {decided} decided in phase 1)"


def set_blocks(summary: Summary, level: str = "##") -> list[str]:
    """One block per workspace set (its planner table and every pair, then the same on its phase-2
    episodes), as Markdown lines; none when the run has a single set, whose block is the pooled one."""
    sets = summary.get("sets", {})
    if len(sets) < 2:
        return []
    lines: list[str] = []
    for name, b in sets.items():
        p2 = b["phase2"]
        lines += [f"{level} {set_heading(name, b, b['decided_in_phase1'])}", "", planner_table(b["planners"]), "",
                  f"Paired differences in `{name}` (same episodes):", "", pair_table(b["paired"]), "",
                  f"{level}# {phase2_heading(p2, b['decided_in_phase1'], f' in `{name}`')}", "", planner_table(p2["planners"]), "",
                  f"Paired differences in `{name}`, phase 2:", "", pair_table(p2["paired"]), ""]
    return lines


def printed_summary(summary: Summary) -> str:
    """What ``alcon benchmark`` prints: the pooled table, then the phase-2 one, then one per
    workspace set (when there are several), each with its :func:`reference_table` (the pooled
    references throughout); every pair is in ``report.md`` and ``summary.json``."""
    refs = references(summary)
    best = best_planner(summary)
    what = " and ".join(f"`{r}`" + (" (best non-oracle, pooled SPL)" if r == best else "") for r in refs)
    several = len(summary.get("sets", {})) > 1

    def tables(b: Block) -> list[str]:
        pairs = reference_table(b, refs)
        return [planner_table(b["planners"]), ""] + ([f"Paired ΔSPL (same episodes) against {what}:", "", pairs, ""] if pairs else [])

    pooled: Block = {"episodes": summary["phase2"]["episodes"] + summary["decided_in_phase1"],
                     "planners": summary["planners"], "paired": summary["paired"]}
    lines = [f"## {'All sets pooled' if several else 'All episodes'}", ""] + tables(pooled)
    lines += [phase1_line(summary), "", f"## {phase2_heading(summary['phase2'], summary['decided_in_phase1'])}", ""]
    lines += tables(summary["phase2"])
    if several:
        for name, b in summary["sets"].items():
            lines += [f"## {set_heading(name, b, b['decided_in_phase1'])}", ""] + tables(b)
    lines.append("Every pair, pooled, in phase 2" + (" and per set" if several else "") + ": report.md and summary.json.")
    return "\n".join(lines)


def calibration_line(summary: Summary) -> str | None:
    """What the calibrated planners read, or None when the run has none."""
    info = summary.get("calibration")
    if not info or not info["used_by"]:
        return None
    who = ", ".join(info["used_by"])
    if info["fallback"]:
        return f"**w_ALC:** no usable calibration ({info['problem']}); {who} ran the linear rule."
    return f"**w_ALC:** {who} read the calibration `{info['file']}` (sha256 {info['sha256']})."


def write_report(out: Path, summary: Summary, rows: Sequence[EpisodeRow]) -> Path:
    """Write ``report.md`` (and figures, when matplotlib is installed) into ``out``."""
    budget = summary["budget"]
    k_lo, k_hi = summary["k_range_m"]
    n_ws = len(summary["workspaces"])
    figures: list[tuple[str, str]] = []
    try:
        from alcon.eval.figures import write_benchmark_figures

        figures = write_benchmark_figures(out, summary, rows)
    except ImportError:
        pass
    sets = list(summary.get("sets", {}))
    parts = [
        "# alcon benchmark",
        "",
        f"alcon {summary['alcon_version']}, seed {summary['seed']}, {summary['episodes']} episodes on {n_ws} workspace(s) "
        f"(set(s): {', '.join(sets) or 'none'}), K ~ U[{k_lo}, {k_hi}] m, prior failure rate {summary['prior_failure_rate']}, "
        f"{summary['n_targets']} target(s) per episode.",
        "",
        f"**Budget:** at most {budget['decisions']} subgoal decisions or {budget['path_m']} m of path per episode; "
        f"the first {summary['rf_decisions']} decisions use RF for every planner.",
        "",
    ]
    cal = calibration_line(summary)
    if cal is not None:
        parts += [cal, ""]
    p2 = summary["phase2"]
    parts += [
        "## Results" + (" (all sets pooled)" if len(sets) > 1 else ""),
        "",
        results_table(summary),
        "",
        "## Paired differences (same episodes)",
        "",
        paired_table(summary),
        "",
        f"## {phase2_heading(p2, summary['decided_in_phase1'])}",
        "",
        phase1_line(summary),
        "",
        planner_table(p2["planners"]),
        "",
        "### Paired differences in phase 2 (same episodes)",
        "",
        pair_table(p2["paired"]),
        "",
        *set_blocks(summary),
    ]
    for title, name in figures:
        parts += [f"## {title}", "", f"![{title}]({name})", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(parts))
    return path
