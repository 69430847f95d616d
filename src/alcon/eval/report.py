"""``report.md``: the results table, the step budget and the paired deltas, pooled and per
workspace set (SPEC §13)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from alcon._io import atomic_write_text
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import PairedSummary, PlannerSummary, Summary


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


def pair_table(paired: Mapping[str, PairedSummary]) -> str:
    """A Markdown table of every pair's paired SPL difference."""
    lines = ["| pair | ΔSPL | paired 95% CI | n |", "|---|---|---|---|"]
    for key, p in paired.items():
        lo, hi = p["ci95"]
        lines.append(f"| {key} | {p['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {p['n']} |")
    return "\n".join(lines)


def results_table(summary: Summary) -> str:
    """The pooled :func:`planner_table`."""
    return planner_table(summary["planners"])


def paired_table(summary: Summary) -> str:
    """The pooled :func:`pair_table`."""
    return pair_table(summary["paired"])


def set_blocks(summary: Summary, level: str = "##") -> list[str]:
    """One block per workspace set (its planner table and paired differences), as Markdown lines;
    none when the run has a single set, whose block is the pooled one."""
    sets = summary.get("sets", {})
    if len(sets) < 2:
        return []
    lines: list[str] = []
    for name, block in sets.items():
        lines += [f"{level} Set `{name}` ({block['episodes']} episodes)", "", planner_table(block["planners"]), "",
                  f"Paired differences in `{name}` (same episodes):", "", pair_table(block["paired"]), ""]
    return lines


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
    parts += [
        "## Results" + (" (all sets pooled)" if len(sets) > 1 else ""),
        "",
        results_table(summary),
        "",
        "## Paired differences (same episodes)",
        "",
        paired_table(summary),
        "",
        *set_blocks(summary),
    ]
    for title, name in figures:
        parts += [f"## {title}", "", f"![{title}]({name})", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(parts))
    return path
