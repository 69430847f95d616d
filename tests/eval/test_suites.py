"""Named protocols (SPEC §15): the suites' rules, their workspaces, and what the command line overrides."""

from __future__ import annotations

import gzip
import json
import runpy
import shutil
from pathlib import Path

import pytest

from alcon.cli import build_parser, main
from alcon.errors import AlconError
from alcon.eval.suites import SUITES, suite, suite_workspaces
from alcon.sim.episodes import EpisodeConfig

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


def test_the_ld_alc_suite_is_spec_15() -> None:
    ld = suite("ld-alc").episode
    assert (ld.prior_model, ld.change.rate, ld.n_targets) == ("mapped", 0.3, 2)
    assert (ld.min_start_distance_m, ld.max_start_distance_m, ld.max_decisions, ld.max_path_m) == (8.0, 40.0, 100, 250.0)
    # Everything else is the paper's protocol, and the paper suite is the default protocol itself.
    assert (ld.k_min_m, ld.k_max_m, ld.rf_decisions, ld.prior_failure_rate) == (0.5, 6.0, 5, 0.0)
    assert SUITES["paper"].episode == EpisodeConfig()
    with pytest.raises(AlconError, match="unknown suite 'x'; choose from paper, ld-alc"):
        suite("x")


def test_without_a_data_folder_ld_alc_runs_on_procedural_office_floors(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ALCON_DATA_DIR", raising=False)
    assert suite_workspaces(suite("ld-alc"), None) == tuple(f"procedural-building:{i}" for i in range(16))
    assert suite_workspaces(suite("paper"), None) == tuple(f"procedural:{i}" for i in range(16))


def test_a_data_folder_adds_its_floors_and_its_logs_converted_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    log_text = runpy.run_path(str(Path(__file__).parents[1] / "world" / "test_log_workspace.py"))["_log_text"]  # a hand-made room

    data = tmp_path / "data"
    (data / "workspaces" / "buildings").mkdir(parents=True)
    (data / "logs").mkdir()
    floor = DATA / "workspaces" / "buildings"
    if floor.is_dir():
        first = sorted(floor.glob("*.yaml"))[0]
        for f in floor.glob(first.stem + ".*"):
            shutil.copy(f, data / "workspaces" / "buildings" / f.name)
    (data / "logs" / "room-corrected.log.gz").write_bytes(gzip.compress(log_text().encode()))
    monkeypatch.setenv("ALCON_CACHE_DIR", str(tmp_path / "cache"))
    names = suite_workspaces(suite("ld-alc"), data)
    floors = [n for n in names if "/workspaces/buildings/" in n]
    logs = [n for n in names if "log-workspaces" in n]
    assert names[:16] == tuple(f"procedural-building:{i}" for i in range(16))
    assert len(floors) == (1 if floor.is_dir() else 0) and len(logs) == 1
    converted = Path(logs[0])
    assert converted.parent.parent == tmp_path / "cache" / "log-workspaces" and converted.name == "room-corrected.yaml"
    stamp = converted.stat().st_mtime_ns
    assert suite_workspaces(suite("ld-alc"), data)[-1] == logs[0] and converted.stat().st_mtime_ns == stamp  # not again


def test_options_given_override_the_suite_and_the_rest_comes_from_it() -> None:
    from alcon.cli import _protocol

    args = build_parser().parse_args(["benchmark", "--suite", "ld-alc", "--change-rate", "0", "--targets", "1"])
    episode, _, _ = _protocol(args, suite(args.suite).episode)
    assert (episode.change.rate, episode.n_targets) == (0.0, 1)  # given, though equal to the paper's defaults
    assert (episode.prior_model, episode.max_path_m, episode.min_start_distance_m) == ("mapped", 250.0, 8.0)  # the suite's
    plain, _, _ = _protocol(build_parser().parse_args(["benchmark"]), suite("paper").episode)
    assert plain == EpisodeConfig()


def test_summary_records_the_suite_and_the_whole_protocol(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["benchmark", "--suite", "ld-alc", "--workspaces", "procedural-building:1", "--planners", "rf",
                 "--episodes", "1", "--change-rate", "0", "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["suite"] == "ld-alc" and s["workspaces"] == ["procedural-building:1"]
    assert s["protocol"]["prior_model"] == "mapped" and s["protocol"]["change"]["rate"] == 0.0
    assert s["protocol"]["max_decisions"] == 100 and s["budget"] == {"decisions": 100, "path_m": 250.0}
    assert s["robot"]["radius_m"] == 0.18
