"""``alcon benchmark`` end to end on three shared apartments, and its refusals (SPEC §13)."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from alcon.cli import main
from alcon.eval.rows import EpisodeRow
from alcon.world.catalog import open_workspace

pytestmark = pytest.mark.slow

APARTMENTS = ("r2v_00043683_0001", "r2v_000b0513_0001", "r2v_0019d40d_0002")
PLANNERS = ("rf", "nf", "oracle")
SPEC_COLUMNS = (
    "episode", "planner", "workspace", "seed",
    "start_x", "start_y", "start_yaw", "target_id", "target_label", "target_x", "target_y", "pvp_x", "pvp_y",
    "k_m", "pred_x", "pred_y", "prior_failed", "n_targets",
    "shortest_m", "path_m", "success", "spl", "soft_spl", "dtg_m", "decisions", "decision_ms_median",
)
EPISODE_COLUMNS = [c for c in SPEC_COLUMNS[:18] if c != "planner"] + ["shortest_m"]
SUMMARY_KEYS = {"alcon_version", "seed", "episodes", "budget", "workspaces", "k_range_m", "prior_failure_rate", "planners", "paired",
                "sets", "calibration", "oracles", "decided_in_phase1", "phase2"}
PLANNER_KEYS = {"n", "spl", "spl_ci95", "success_rate", "soft_spl", "dtg_m", "path_m", "decisions", "decision_ms_median"}


def pair(paired: list[dict[str, object]], a: str, b: str) -> dict[str, object]:
    """The record of a − b in summary.json's ``paired``."""
    (found,) = [p for p in paired if (p["a"], p["b"]) == (a, b)]
    return found


def maps(shared_workspaces: Path) -> list[str]:
    paths = [shared_workspaces / "apartments" / f"{name}.yaml" for name in APARTMENTS]
    for p in paths:
        if not p.is_file():
            pytest.skip(f"{p} is missing")
    return [str(p) for p in paths]


def run_cli(out: Path, workspaces: list[str], *extra: str) -> int:
    return main(["benchmark", "--workspaces", *workspaces, "--planners", ",".join(PLANNERS),
                 "--episodes", "4", "--out", str(out), "--quiet", *extra])


def one_per_episode(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """The episode columns are the same for every planner (checked below): one row per episode."""
    return list({r["episode"]: r for r in rows}.values())


def read_rows(out: Path) -> list[dict[str, object]]:
    con = sqlite3.connect(out / "episodes.sqlite")
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute("SELECT * FROM episodes ORDER BY episode, planner")]
    finally:
        con.close()


@pytest.fixture(scope="module")
def bench(shared_workspaces: Path, tmp_path_factory: pytest.TempPathFactory):
    """The default (furnished) benchmark: 4 episodes x 3 planners on 3 apartments."""
    workspaces = maps(shared_workspaces)
    out = tmp_path_factory.mktemp("bench") / "out"
    code = run_cli(out, workspaces)
    return code, out, workspaces


@pytest.fixture(scope="module")
def bench_plain(shared_workspaces: Path, tmp_path_factory: pytest.TempPathFactory):
    """The same benchmark on the maps as they are (``--no-furnish``)."""
    workspaces = maps(shared_workspaces)
    out = tmp_path_factory.mktemp("bench_plain") / "out"
    code = run_cli(out, workspaces, "--no-furnish")
    return code, out, workspaces


def test_benchmark_writes_its_three_outputs(bench) -> None:
    code, out, _ = bench
    assert code == 0
    assert {"summary.json", "episodes.sqlite", "report.md"} <= {p.name for p in out.iterdir()}


def test_summary_json_follows_the_schema(bench) -> None:
    _, out, workspaces = bench
    s = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    assert s["seed"] == 0 and s["episodes"] == 4
    assert s["budget"] == {"decisions": 60, "path_m": 150}
    assert s["workspaces"] == workspaces
    assert s["k_range_m"] == [0.5, 6.0] and s["prior_failure_rate"] == 0.0
    assert isinstance(s["alcon_version"], str)
    assert list(s["planners"]) == list(PLANNERS)
    for p in s["planners"].values():
        assert PLANNER_KEYS <= set(p)
        assert p["n"] == 4
        assert len(p["spl_ci95"]) == 2 and p["spl_ci95"][0] <= p["spl"] <= p["spl_ci95"][1]
    assert [(p["a"], p["b"]) for p in s["paired"]] == [("nf", "rf"), ("oracle", "rf"), ("oracle", "nf")]
    for p in s["paired"]:
        assert {"a", "b", "delta_spl", "ci95", "n"} <= set(p) and len(p["ci95"]) == 2
    assert s["oracles"] == ["oracle"]
    assert list(s["phase2"]["planners"]) == list(PLANNERS) and len(s["phase2"]["paired"]) == 3


def test_sqlite_has_one_row_per_episode_and_planner(bench) -> None:
    _, out, workspaces = bench
    rows = read_rows(out)
    assert len(rows) == 12
    assert set(SPEC_COLUMNS) <= set(rows[0])
    assert {(r["episode"], r["planner"]) for r in rows} == {(e, p) for e in range(4) for p in PLANNERS}
    for r in rows:
        assert r["workspace"] in workspaces
        assert r["seed"] == 0 and r["n_targets"] == 1 and r["prior_failed"] == 0
        assert 0.5 <= r["k_m"] <= 6.0
        assert 4.0 - 1e-9 <= r["shortest_m"] <= 30.0 + 1e-9
        assert r["success"] in (0, 1)
        assert r["spl"] == pytest.approx(r["success"] * r["shortest_m"] / max(r["path_m"], r["shortest_m"]))
        assert r["decisions"] <= 60 and r["path_m"] <= 150.0 + 0.5
    # Identical episodes for every planner.
    for e in range(4):
        same = [tuple(r[c] for c in EPISODE_COLUMNS) for r in rows if r["episode"] == e]
        assert len(set(same)) == 1


def test_summary_agrees_with_the_rows(bench) -> None:
    _, out, _ = bench
    s = json.loads((out / "summary.json").read_text())
    rows = read_rows(out)
    spl = {p: [r["spl"] for r in sorted((r for r in rows if r["planner"] == p), key=lambda r: r["episode"])] for p in PLANNERS}
    for p in PLANNERS:
        mine = [r for r in rows if r["planner"] == p]
        assert s["planners"][p]["spl"] == pytest.approx(np.mean(spl[p]))
        assert s["planners"][p]["success_rate"] == pytest.approx(np.mean([r["success"] for r in mine]))
        assert s["planners"][p]["path_m"] == pytest.approx(np.mean([r["path_m"] for r in mine]))
    assert pair(s["paired"], "oracle", "rf")["delta_spl"] == pytest.approx(np.mean(np.subtract(spl["oracle"], spl["rf"])))
    assert pair(s["paired"], "nf", "rf")["delta_spl"] == pytest.approx(np.mean(np.subtract(spl["nf"], spl["rf"])))
    # decided in phase 1: every planner's row a success within the first 5 decisions
    early = {e for e in range(4) if all(r["success"] and r["decisions"] <= 5 for r in rows if r["episode"] == e)}
    assert s["decided_in_phase1"] == len(early) and s["phase2"]["episodes"] == 4 - len(early)
    for p in PLANNERS:
        late = [r["spl"] for r in rows if r["planner"] == p and r["episode"] not in early]
        assert s["phase2"]["planners"][p]["n"] == len(late)
        if late:
            assert s["phase2"]["planners"][p]["spl"] == pytest.approx(np.mean(late))


def test_report_has_the_table_and_the_budget(bench) -> None:
    _, out, _ = bench
    text = (out / "report.md").read_text()
    s = json.loads((out / "summary.json").read_text())
    assert "| planner | n | SPL |" in text
    for p in PLANNERS:
        line = next(line for line in text.splitlines() if line.startswith(f"| {p} |"))
        assert f"| {s['planners'][p]['spl']:.3f} |" in line
    assert "**Budget:** at most 60 subgoal decisions or 150.0 m of path per episode" in text
    assert "| nf | rf |" in text and "| oracle | nf |" in text
    assert f"## Phase 2 ({s['phase2']['episodes']} episodes; {s['decided_in_phase1']} decided in phase 1 left out)" in text


def test_report_comes_with_png_figures(bench) -> None:
    pytest.importorskip("matplotlib", reason="figures need the 'viz' extra")
    _, out, _ = bench
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs, "no PNG figure next to report.md"
    text = (out / "report.md").read_text()
    assert all(f"({name})" in text for name in pngs)


def test_benchmark_prints_the_table_and_the_budget(shared_workspaces: Path, tmp_path: Path, capsys) -> None:
    workspaces = maps(shared_workspaces)[:1]
    out = tmp_path / "out"
    assert main(["benchmark", "--workspaces", *workspaces, "--planners", "nf", "--episodes", "1",
                 "--out", str(out), "--quiet", "--no-furnish"]) == 0
    printed = capsys.readouterr().out
    assert "| planner | n | SPL |" in printed and "\n| nf | 1 |" in printed
    assert "Decided in phase 1: " in printed and "## Phase 2 (" in printed
    assert "budget: 60 decisions or 150.0 m per episode" in printed


def test_two_workspace_sets_get_a_block_each(shared_workspaces: Path, tmp_path: Path, capsys) -> None:
    """An apartment and a copy of another one in a folder of its own: two sets, each with its block."""
    import shutil

    first, second = maps(shared_workspaces)[:2]
    other = tmp_path / "other"
    other.mkdir()
    stem = Path(second).with_suffix("")
    for f in stem.parent.glob(stem.name + ".*"):
        shutil.copy(f, other / f.name)
    out = tmp_path / "out"
    assert main(["benchmark", "--workspaces", first, str(other), "--planners", "rf,nf", "--episodes", "4", "--out", str(out),
                 "--quiet", "--no-furnish"]) == 0
    printed = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert list(s["sets"]) == ["apartments", "other"]
    rows = read_rows(out)
    for name, block in s["sets"].items():
        mine = [r for r in rows if Path(str(r["workspace"])).parent.name == name]
        assert block["episodes"] == len({r["episode"] for r in mine})
        for p in ("rf", "nf"):
            spl = [r["spl"] for r in mine if r["planner"] == p]
            assert block["planners"][p]["n"] == len(spl)
            if spl:
                assert block["planners"][p]["spl"] == pytest.approx(np.mean(spl))
        assert pair(block["paired"], "nf", "rf")["n"] == block["episodes"]
        heading = f"## Set `{name}` ({block['episodes']} episodes, {block['decided_in_phase1']} decided in phase 1)"
        assert f"\n{heading}\n" in printed and f"\n{heading}\n" in (out / "report.md").read_text()
        assert block["phase2"]["episodes"] == block["episodes"] - block["decided_in_phase1"]
    assert sum(b["episodes"] for b in s["sets"].values()) == 4
    assert s["calibration"]["used_by"] == [] and not s["calibration"]["fallback"]
    assert sum(b["decided_in_phase1"] for b in s["sets"].values()) == s["decided_in_phase1"]
    # printed: each planner against the best non-oracle and rf, one row per planner
    assert "## All sets pooled" in printed and "| planner | − " in printed and "| nf | rf |" not in printed


def test_shortest_is_recomputable_from_the_plain_maps(bench_plain, ell_from_map) -> None:
    code, out, _ = bench_plain
    assert code == 0
    rows = read_rows(out)
    assert len(rows) == 12
    for r in one_per_episode(rows):
        got = ell_from_map(open_workspace(str(r["workspace"]), r["furnish_seed"]), EpisodeRow(**r))
        assert got == pytest.approx(r["shortest_m"], abs=1e-6)


def test_furnished_shortest_is_recomputable_with_the_furnish_seed(bench, ell_from_map) -> None:
    """Today's recipe: the furnish seed lives only in summary.json; the map plus that seed give l."""
    _, out, _ = bench
    seed = json.loads((out / "summary.json").read_text())["furnish"]["seed"]
    for r in one_per_episode(read_rows(out)):
        got = ell_from_map(open_workspace(str(r["workspace"]), seed), EpisodeRow(**r))
        assert got == pytest.approx(r["shortest_m"], abs=1e-6)


def test_furnished_shortest_is_recomputable_from_the_map_alone(bench, ell_from_map) -> None:
    _, out, _ = bench
    for r in one_per_episode(read_rows(out)):
        got = ell_from_map(open_workspace(str(r["workspace"]), r["furnish_seed"]), EpisodeRow(**r))
        assert got is not None, f"episode {r['episode']}: target {r['target_id']} ({r['target_label']}) is not in the map"
        assert got == pytest.approx(r["shortest_m"], abs=1e-6)


# ------------------------------------------------------------------------------------------
# Refusals: exit code 2, one line on stderr, nothing written


def refused(capsys, out: Path, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("alcon: error: ")
    assert not out.exists() or not any(out.iterdir())
    return lines[0]


def test_missing_map_file_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    missing = tmp_path / "nowhere" / "gone.yaml"
    line = refused(capsys, out, ["benchmark", "--workspaces", str(missing), "--episodes", "1", "--out", str(out)])
    assert str(missing) in line


def test_map_with_a_missing_image_is_refused_before_any_output(shared_workspaces: Path, tmp_path: Path, capsys) -> None:
    good = maps(shared_workspaces)
    lone = tmp_path / "maps" / Path(good[0]).name
    lone.parent.mkdir()
    lone.write_text(Path(good[0]).read_text())  # the YAML without its PGM
    out = tmp_path / "out"
    line = refused(capsys, out, ["benchmark", "--workspaces", good[1], str(lone), "--episodes", "1", "--out", str(out)])
    assert lone.stem + ".pgm" in line


def test_unknown_planner_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    line = refused(capsys, out, ["benchmark", "--planners", "rf,teleport", "--episodes", "1", "--out", str(out)])
    assert "teleport" in line


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--k-min", "-1"], "k-min"),
        (["--k-min", "3", "--k-max", "2"], "k-max"),
        (["--prior-failure-rate", "1.5"], "prior-failure-rate"),
        (["--episodes", "0"], "episodes"),
        (["--targets", "0"], "targets"),
    ],
)
def test_bad_numbers_are_refused(tmp_path: Path, capsys, args: list[str], word: str) -> None:
    out = tmp_path / "out"
    line = refused(capsys, out, ["benchmark", *args, "--out", str(out)])
    assert word in line
