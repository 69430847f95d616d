"""Crash safety: a benchmark killed with SIGKILL mid-run resumes to the same result (SPEC §13).

``episodes.sqlite`` commits one transaction per finished job (one episode, every planner), so a
kill loses at most the job in flight; ``--resume`` runs only the missing (episode, planner) pairs.
``summary.json`` and ``report.md`` are written once, at the end, through a temporary file and a
rename, so a reader never sees half of one.

Comparisons drop ``decision_ms_median`` at every level: it is the wall-clock median time of the
planner's decisions, which changes from run to run with machine load, so it is the one field of a
row (and of the summary) that is not a function of the seed.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from alcon._io import atomic_write_text, ensure_writable_dir
from alcon.errors import AlconError

SHARED_APARTMENTS = Path(__file__).resolve().parents[3] / "shared" / "data" / "workspaces" / "apartments"
PLANNERS = ("rf", "nf")
EPISODES = 8
TIMING = "decision_ms_median"


def workspaces(tmp_path: Path) -> list[Path]:
    """Three shared apartments, or three hand-made maps where the shared data is absent."""
    found = sorted(SHARED_APARTMENTS.glob("*.yaml"))[:3] if SHARED_APARTMENTS.is_dir() else []
    if len(found) == 3:
        return found
    from PIL import Image

    out = []
    for k, n in enumerate((80, 90, 100)):
        folder = tmp_path / "maps"
        folder.mkdir(exist_ok=True)
        pix = np.full((n, n), 205, np.uint8)
        pix[2:-2, 2:-2] = 0
        pix[4:-4, 4:-4] = 254
        pix[4 : n // 2, n // 2 : n // 2 + 2] = 0  # an inner wall
        name = f"w{k}"
        (folder / f"{name}.pgm").write_bytes(b"P5\n%d %d\n255\n" % (n, n) + pix.tobytes())
        (folder / f"{name}.yaml").write_text(
            f"image: {name}.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        Image.fromarray((pix == 254).astype(np.uint8)).save(folder / f"{name}.rooms.png")
        objects = [
            {"id": 0, "label": "toilet", "center": [1.0, 1.0], "size": [0.4, 0.6], "room": 1, "solid": True},
            {"id": 1, "label": "kitchen counter", "center": [n * 0.1 - 1.0, n * 0.1 - 1.2], "size": [1.2, 0.55], "room": 1, "solid": True},
        ]
        doc = {"format": "alcon.semantics/1", "map": f"{name}.yaml", "source": "test", "rooms": [{"id": 1, "type": "kitchen"}],
               "room_image": f"{name}.rooms.png", "objects": objects}
        (folder / f"{name}.semantics.json").write_text(json.dumps(doc))
        out.append(folder / f"{name}.yaml")
    return out


def command(maps: list[Path], out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "alcon", "benchmark", "--workspaces", *map(str, maps), "--planners", ",".join(PLANNERS),
        "--episodes", str(EPISODES), "--out", str(out), "--backend", "serial", "--quiet", *extra,
    ]


def without_timing(value: Any) -> Any:
    """``value`` with every ``decision_ms_median`` key removed, at any depth."""
    if isinstance(value, dict):
        return {k: without_timing(v) for k, v in value.items() if k != TIMING}
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value


def db_rows(path: Path) -> list[dict[str, Any]]:
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
        db.row_factory = sqlite3.Row
        return [without_timing(dict(r)) for r in db.execute("SELECT * FROM episodes ORDER BY episode, planner")]


def count_rows(path: Path) -> int | None:
    """Rows committed so far, read through a read-only connection; None before the table exists."""
    if not path.exists():
        return None
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1.0)
        try:
            return int(db.execute("SELECT count(*) FROM episodes").fetchone()[0])
        finally:
            db.close()
    except sqlite3.OperationalError:
        return None


def summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_sigkill_then_resume_matches_an_uninterrupted_run(tmp_path: Path) -> None:
    maps = workspaces(tmp_path)
    total = EPISODES * len(PLANNERS)

    # The reference: one uninterrupted run.
    ref = tmp_path / "ref"
    done = subprocess.run(command(maps, ref), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(db_rows(ref / "episodes.sqlite")) == total, "the reference run must have no skipped episode"

    # The same run, killed with SIGKILL once some but not all rows are committed.
    out = tmp_path / "killed"
    db = out / "episodes.sqlite"
    proc = subprocess.Popen(command(maps, out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            n = count_rows(db)
            if n is not None:
                seen.add(n)
                if n >= 2 * len(PLANNERS):
                    break
            assert proc.poll() is None, "the run ended before it could be killed"
            time.sleep(0.02)
        else:
            pytest.fail("no rows were committed within 120 s")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    # One transaction per job: the reader never saw part of a job's rows.
    assert all(n % len(PLANNERS) == 0 for n in seen), f"row counts seen while running: {sorted(seen)}"
    partial = count_rows(db)
    assert partial is not None and 0 < partial < total, f"{partial} of {total} rows: not an interrupted run"
    # Nothing half-written: the outputs of the end of the run do not exist, nor do temporary files.
    left = sorted(p.name for p in out.iterdir())
    assert not [n for n in left if n in ("summary.json", "report.md") or n.endswith(".tmp")], left

    # Without --resume the interrupted run is refused, untouched.
    again = subprocess.run(command(maps, out), capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "--resume" in again.stderr and "Traceback" not in again.stderr
    assert count_rows(db) == partial

    resumed = subprocess.run(command(maps, out, "--resume"), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr

    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as conn:
        counts = conn.execute("SELECT episode, planner, count(*) FROM episodes GROUP BY episode, planner").fetchall()
    assert {(e, p) for e, p, _ in counts} == {(e, p) for e in range(EPISODES) for p in PLANNERS}
    assert all(c == 1 for _, _, c in counts), "every (episode, planner) row exactly once"
    assert db_rows(db) == db_rows(ref / "episodes.sqlite")
    assert without_timing(summary(out)) == without_timing(summary(ref))
    assert summary(out)["skipped_episodes"] == summary(ref)["skipped_episodes"] == 0

    # Resuming a finished run runs nothing and writes the same summary again.
    before = db_rows(db)
    finished = subprocess.run(command(maps, out, "--resume"), capture_output=True, text=True, timeout=120)
    assert finished.returncode == 0, finished.stderr
    assert db_rows(db) == before
    assert without_timing(summary(out)) == without_timing(summary(ref))


# --------------------------------------------------------------------------------------------------
# Atomic writes


def test_summary_and_report_are_written_by_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """summary.json and report.md reach their names only through os.replace of a temporary file."""
    from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
    from alcon.eval.runner import RunConfig

    renamed: list[tuple[str, str]] = []
    real_replace = os.replace

    def recording_replace(src: Any, dst: Any, *a: Any, **k: Any) -> None:
        renamed.append((str(src), str(dst)))
        real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", recording_replace)
    maps = workspaces(tmp_path)[:1]
    out = tmp_path / "out"
    config = BenchmarkConfig(run=RunConfig(tuple(map(str, maps)), 0), planners=("nf",), episodes=1, out=out, progress=False)
    run_benchmark(config)
    for name in ("summary.json", "report.md"):
        final = str(out / name)
        sources = [s for s, d in renamed if d == final]
        assert len(sources) == 1, f"{name} was not written by one rename: {renamed}"
        src = Path(sources[0])
        assert src.parent == out and src.name.startswith(f".{name}.") and src.name.endswith(".tmp")
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_atomic_write_failure_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "summary.json"
    target.write_text("old\n")

    def broken_replace(src: Any, dst: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        atomic_write_text(target, "new\n")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"], "the temporary file is removed"


def test_atomic_write_interrupted_mid_write_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "report.md"
    target.write_text("old\n")

    def interrupted_fsync(fd: int) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted_fsync)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "new\n" * 1000)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_atomic_write_gives_ordinary_permissions(tmp_path: Path) -> None:
    """Not mkstemp's private 0o600: results must be readable like any file the user writes."""
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "summary.json", "{}\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "summary.json").stat().st_mode) == 0o644


def test_atomic_write_refuses_a_missing_folder_with_one_line(tmp_path: Path) -> None:
    with pytest.raises(AlconError) as info:
        atomic_write_text(tmp_path / "missing" / "summary.json", "{}")
    assert "\n" not in str(info.value) and str(tmp_path / "missing") in str(info.value)


def test_ensure_writable_dir_leaves_no_probe(tmp_path: Path) -> None:
    out = ensure_writable_dir(tmp_path / "a" / "b")
    assert out.is_dir() and list(out.iterdir()) == []


def test_atomic_write_of_several_files_renames_none_when_one_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A map's image and YAML: a failure writing the second leaves the first file old too."""
    from alcon._io import atomic_write_files

    image, yaml = tmp_path / "m.pgm", tmp_path / "m.yaml"
    image.write_bytes(b"old image")
    yaml.write_text("old yaml")
    real_fsync, calls = os.fsync, []

    def fsync_failing_second(fd: int) -> None:
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync_failing_second)
    with pytest.raises(OSError):
        atomic_write_files([(image, b"new image"), (yaml, b"new yaml")])
    assert (image.read_bytes(), yaml.read_text()) == (b"old image", "old yaml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml"]
    monkeypatch.setattr(os, "fsync", real_fsync)
    atomic_write_files([(image, b"new image"), (yaml, b"new yaml")])
    assert (image.read_bytes(), yaml.read_text()) == (b"new image", "new yaml")
