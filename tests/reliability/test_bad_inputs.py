"""Bad input: one line on stderr naming the input and the problem, exit code 2, no traceback, and
nothing half-written in ``--out`` (SPEC §13, the CLI contract of :mod:`alcon.errors`).

Each case runs ``alcon.cli.main([...])`` in-process; two also run ``python -m alcon`` as a real
subprocess to prove that no traceback reaches the terminal.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from alcon.cli import main

OUTPUTS = ("summary.json", "report.md", "episodes.sqlite", "episodes.sqlite-wal", "episodes.sqlite-journal")

# --------------------------------------------------------------------------------------------------
# A small valid workspace: 9 x 9 m, walls, free floor, one bathroom, one toilet.

GOOD_YAML = "image: {image}\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
SIZE = 90
TOILET = {"id": 0, "label": "toilet", "center": [1.0, 1.0], "size": [0.4, 0.6], "room": 1, "solid": True}


def pgm_bytes(pixels: np.ndarray) -> bytes:
    h, w = pixels.shape
    return b"P5\n# CREATOR: test\n%d %d\n255\n" % (w, h) + np.ascontiguousarray(pixels, np.uint8).tobytes()


def room_pixels(n: int = SIZE) -> np.ndarray:
    """Image order (row 0 = max y): unknown margin, a 2-cell wall, free floor."""
    pix = np.full((n, n), 205, np.uint8)
    pix[2:-2, 2:-2] = 0
    pix[4:-4, 4:-4] = 254
    return pix


def write_map(
    folder: Path,
    pixels: np.ndarray | None = None,
    *,
    name: str = "w",
    res: Any = 0.1,
    semantics: bool = True,
    rooms: list[dict[str, Any]] | None = None,
    room_ids: np.ndarray | None = None,
    objects: list[dict[str, Any]] | None = None,
) -> Path:
    """``NAME.yaml`` + ``NAME.pgm`` (+ ``NAME.semantics.json`` and ``NAME.rooms.png``) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    pixels = room_pixels() if pixels is None else pixels
    (folder / f"{name}.pgm").write_bytes(pgm_bytes(pixels))
    yaml_path = folder / f"{name}.yaml"
    yaml_path.write_text(GOOD_YAML.format(image=f"{name}.pgm", res=res))
    if semantics:
        ids = (pixels == 254).astype(np.uint8) if room_ids is None else room_ids
        Image.fromarray(ids).save(folder / f"{name}.rooms.png")
        doc = {
            "format": "alcon.semantics/1",
            "map": f"{name}.yaml",
            "source": "reliability test",
            "rooms": [{"id": 1, "type": "bathroom"}] if rooms is None else rooms,
            "room_image": f"{name}.rooms.png",
            "objects": [dict(TOILET)] if objects is None else objects,
        }
        (folder / f"{name}.semantics.json").write_text(json.dumps(doc))
    return yaml_path


def bench(yaml_paths: Path | list[Path], out: Path, *extra: str, planners: str = "rf", episodes: int = 2) -> list[str]:
    paths = yaml_paths if isinstance(yaml_paths, list) else [yaml_paths]
    return [
        "benchmark", "--workspaces", *map(str, paths), "--planners", planners, "--episodes", str(episodes),
        "--no-furnish", "--quiet", "--out", str(out), *extra,
    ]


def run_cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def assert_refused(rc: int, err: str, *fragments: str, out: Path | None = None) -> str:
    """Exit 2, exactly one ``alcon: error:`` line holding every fragment, no traceback, no output."""
    assert rc == 2, f"exit code {rc}, stderr: {err!r}"
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"want one line on stderr, got {lines!r}"
    line = lines[0]
    assert line.startswith("alcon: error: "), line
    for f in fragments:
        assert f in line, f"{f!r} not in {line!r}"
    if out is not None:
        assert_nothing_written(out)
    return line


def assert_nothing_written(out: Path) -> None:
    if not out.exists():
        return
    if out.is_dir():
        left = sorted(p.name for p in out.iterdir())
        written = [n for n in left if n in OUTPUTS or n.endswith(".tmp") or n.startswith(".alcon-probe-") or n.endswith(".png")]
        assert not written, f"refusal left {written} in {out}"


@pytest.fixture
def good_map(tmp_path: Path) -> Path:
    return write_map(tmp_path / "good")


def test_good_map_runs(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    """The control: the valid map of these tests runs and writes its outputs."""
    out = tmp_path / "out"
    rc, stdout, err = run_cli(capsys, bench(good_map, out))
    assert rc == 0, err
    assert (out / "summary.json").is_file() and (out / "report.md").is_file()
    assert json.loads((out / "summary.json").read_text())["planners"]["rf"]["n"] == 2


# --------------------------------------------------------------------------------------------------
# (1) a missing map file


def test_missing_map_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(missing, out))
    assert_refused(rc, err, str(missing), "no such file", out=out)


def test_missing_image_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m")
    (tmp_path / "m" / "w.pgm").unlink()
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, "w.pgm", "not found", out=out)


def test_missing_map_file_subprocess(tmp_path: Path) -> None:
    """A real ``python -m alcon``: the user sees one line and exit code 2, never a traceback."""
    missing = tmp_path / "nope.yaml"
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "alcon", *bench(missing, out)], capture_output=True, text=True, timeout=120)
    assert proc.stdout == ""
    assert_refused(proc.returncode, proc.stderr, str(missing), "no such file", out=out)


# --------------------------------------------------------------------------------------------------
# (2) malformed YAML, (3) a missing required key, (4) resolution <= 0


def test_malformed_yaml(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m")
    yaml_path.write_text("image: [w.pgm\nresolution: : 0.1\n")
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(yaml_path), "malformed YAML", out=out)


def test_yaml_that_is_not_a_mapping(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m")
    yaml_path.write_text("- just\n- a list\n")
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(yaml_path), "malformed map YAML", out=out)


@pytest.mark.parametrize("key", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])
def test_missing_required_key(capsys: pytest.CaptureFixture[str], tmp_path: Path, key: str) -> None:
    yaml_path = write_map(tmp_path / "m")
    yaml_path.write_text("".join(line + "\n" for line in yaml_path.read_text().splitlines() if not line.startswith(f"{key}:")))
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(yaml_path), f"missing required key '{key}'", out=out)


@pytest.mark.parametrize("res", ["0", "-0.1", "0.0", ".nan", "-.inf"])
def test_resolution_not_positive(capsys: pytest.CaptureFixture[str], tmp_path: Path, res: str) -> None:
    yaml_path = write_map(tmp_path / "m", res=res)
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(yaml_path), "'resolution' must be", out=out)


# --------------------------------------------------------------------------------------------------
# (5) a corrupt or truncated PGM


def _truncated(b: bytes) -> bytes:
    return b[: len(b) // 2]


def _corrupt_header(b: bytes) -> bytes:
    return b"P5\nxx yy\n255\n" + b[40:]


def _garbage(b: bytes) -> bytes:
    return bytes(np.random.default_rng(0).integers(0, 256, 500, dtype=np.uint8))


def _empty(b: bytes) -> bytes:
    return b""


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (_truncated, "truncated image"),
        (_corrupt_header, "corrupt PGM header"),
        (_garbage, "not a readable image"),
        (_empty, "not a readable image"),
    ],
)
def test_corrupt_or_truncated_pgm(capsys: pytest.CaptureFixture[str], tmp_path: Path, damage: Any, problem: str) -> None:
    yaml_path = write_map(tmp_path / "m")
    pgm = tmp_path / "m" / "w.pgm"
    pgm.write_bytes(damage(pgm.read_bytes()))
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(pgm), problem, out=out)


def test_truncated_pgm_subprocess(tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m")
    pgm = tmp_path / "m" / "w.pgm"
    pgm.write_bytes(_truncated(pgm.read_bytes()))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "alcon", *bench(yaml_path, out)], capture_output=True, text=True, timeout=120)
    assert_refused(proc.returncode, proc.stderr, str(pgm), "truncated image", out=out)


# --------------------------------------------------------------------------------------------------
# (6) an image whose size disagrees with the sidecar room image


def test_room_image_size_disagrees(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m", room_ids=np.zeros((SIZE - 10, SIZE), np.uint8))
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    line = assert_refused(rc, err, "w.rooms.png", f"the map is {SIZE}x{SIZE}", out=out)
    assert f"{SIZE}x{SIZE - 10}" in line


# --------------------------------------------------------------------------------------------------
# (7) a map with no traversable cell


def _all_occupied() -> np.ndarray:
    return np.zeros((SIZE, SIZE), np.uint8)


def _all_unknown() -> np.ndarray:
    return np.full((SIZE, SIZE), 205, np.uint8)


def _too_narrow() -> np.ndarray:
    """Free cells exist, but a 0.2 m corridor leaves no cell with the robot's 0.18 m clearance."""
    pix = np.zeros((SIZE, SIZE), np.uint8)
    pix[40:42, 5:85] = 254
    return pix


@pytest.mark.parametrize("pixels", [_all_occupied, _all_unknown, _too_narrow])
def test_map_with_no_traversable_cell(capsys: pytest.CaptureFixture[str], tmp_path: Path, pixels: Any) -> None:
    yaml_path = write_map(tmp_path / "m", pixels(), semantics=False)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # today's "episodes skipped" warning
        rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(yaml_path), "no traversable cell", out=out)


# --------------------------------------------------------------------------------------------------
# (8) a target unreachable from every start: skipped with a counted warning, the run completes


def _enclosed_target_map(folder: Path) -> Path:
    """The only object stands in a closed 2 x 2 m box: its success region is outside the workspace."""
    pix = room_pixels()
    pix[40:60, 40:60] = 0
    pix[42:58, 42:58] = 254
    toilet = dict(TOILET, center=[5.0, 4.0], size=[0.2, 0.2])
    return write_map(folder, pix, objects=[toilet])


def test_unreachable_target_is_skipped_with_a_counted_warning(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = _enclosed_target_map(tmp_path / "m")
    out = tmp_path / "out"
    with pytest.warns(UserWarning, match=r"^3 episode\(s\) had no solvable start/target and were skipped$"):
        rc, stdout, err = run_cli(capsys, bench(yaml_path, out, episodes=3))
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["skipped_episodes"] == 3
    assert summary["planners"]["rf"]["n"] == 0
    assert (out / "report.md").is_file()


def test_unreachable_target_warning_on_stderr_subprocess(tmp_path: Path) -> None:
    yaml_path = _enclosed_target_map(tmp_path / "m")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "alcon", *bench(yaml_path, out, episodes=2)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "2 episode(s) had no solvable start/target and were skipped" in proc.stderr
    assert json.loads((out / "summary.json").read_text())["skipped_episodes"] == 2


def test_unreachable_workspace_beside_a_good_one(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    """Another workspace in the list works: the sampler redraws, nothing is skipped."""
    bad = _enclosed_target_map(tmp_path / "m")
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench([bad, good_map], out, episodes=3))
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["skipped_episodes"] == 0
    assert summary["planners"]["rf"]["n"] == 3
    import sqlite3

    with sqlite3.connect(out / "episodes.sqlite") as db:
        assert {w for (w,) in db.execute("SELECT workspace FROM episodes")} == {str(good_map)}


def test_summary_is_strict_json_when_every_episode_is_skipped(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """No episode ran, so the metrics are undefined: null in summary.json, not the non-JSON NaN."""
    yaml_path = _enclosed_target_map(tmp_path / "m")
    out = tmp_path / "out"
    with pytest.warns(UserWarning):
        rc, _, err = run_cli(capsys, bench(yaml_path, out, episodes=1))
    assert rc == 0, err

    def refuse(token: str) -> None:
        raise ValueError(f"non-standard JSON token {token}")

    summary = json.loads((out / "summary.json").read_text(), parse_constant=refuse)
    rf = summary["planners"]["rf"]
    assert rf["n"] == 0 and rf["spl"] is None and rf["spl_ci95"] == [None, None]


# --------------------------------------------------------------------------------------------------
# (9) K < 0 or NaN


@pytest.mark.parametrize(
    ("option", "value", "problem"),
    [
        ("--k-min", "-1", "k-min must be a finite K >= 0, got -1.0"),
        ("--k-max", "nan", "k-max must be a finite K >= 0, got nan"),
        ("--k-max", "inf", "k-max must be a finite K >= 0, got inf"),
        ("--k-min", "7", "k-min (7.0) must not exceed k-max (6.0)"),
    ],
)
def test_bad_k(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path, option: str, value: str, problem: str) -> None:
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(good_map, out, option, value))
    assert_refused(rc, err, problem, out=out)


# --------------------------------------------------------------------------------------------------
# (10) an unknown planner name


def test_unknown_planner(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(good_map, out, planners="rf,bogus"))
    assert_refused(rc, err, "unknown planner 'bogus'", "choose from", "rf", out=out)


# --------------------------------------------------------------------------------------------------
# (11) a corrupt or tampered weights file, detected by the sha256 in its sidecar


@pytest.fixture
def weights_file(tmp_path: Path) -> Path:
    """A real (untrained) weights file and sidecar written by ``save_model``."""
    pytest.importorskip("torch")
    pytest.importorskip("safetensors")
    weights = pytest.importorskip("alcon.learning.weights", reason="alcon.learning.weights is not there yet")
    if not hasattr(weights, "load_model") or not hasattr(weights, "save_model"):
        pytest.skip("alcon.learning.weights.load_model/save_model are not there yet")
    from types import SimpleNamespace

    from alcon.learning.models import PooledCritic, SoftArgmaxActor
    from alcon.learning.train import TrainConfig

    result = SimpleNamespace(
        actor=SoftArgmaxActor(), critic=PooledCritic(), config=TrainConfig(), history=[], train_time_s=0.0, data_time_s=0.0,
        validation={"median_m": 1.0, "mean_m": 1.0, "p90_m": 1.0, "rms_m": 1.0, "rms_x_m": 1.0, "rms_y_m": 1.0, "n": 1},
    )
    # Not loaded here: load_model caches per (path, size, mtime) and would answer from the cache.
    return Path(weights.save_model(tmp_path / "m.safetensors", result))


def test_untampered_weights_load(weights_file: Path) -> None:
    from alcon.learning.weights import load_model

    model, sidecar = load_model(weights_file)
    assert sidecar["sha256"] == hashlib.sha256(weights_file.read_bytes()).hexdigest()


def _flip_byte(b: bytes) -> bytes:
    a = bytearray(b)
    a[len(a) // 2] ^= 0x01
    return bytes(a)


def _zero_sidecar_sha(weights_file: Path) -> None:
    """Tamper with the sidecar: a checksum no file has."""
    from alcon.learning.weights import sidecar_path

    side = sidecar_path(weights_file)
    doc = json.loads(side.read_text())
    doc["sha256"] = "0" * 64
    side.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    "tamper", [_flip_byte, _truncated, lambda b: b + b"\0", _empty], ids=["flipped-byte", "truncated", "appended", "empty"]
)
def test_tampered_weights_file(weights_file: Path, tamper: Any) -> None:
    from alcon.errors import AlconError
    from alcon.learning.weights import load_model

    weights_file.write_bytes(tamper(weights_file.read_bytes()))
    with pytest.raises(AlconError) as info:
        load_model(weights_file)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{weights_file}: ") and "checksum mismatch" in msg


def test_weights_sidecar_says_another_checksum(weights_file: Path) -> None:
    from alcon.errors import AlconError
    from alcon.learning.weights import load_model

    _zero_sidecar_sha(weights_file)
    with pytest.raises(AlconError, match="checksum mismatch"):
        load_model(weights_file)


def test_sidecar_edited_after_a_load_is_rechecked(weights_file: Path) -> None:
    from alcon.errors import AlconError
    from alcon.learning.weights import load_model

    load_model(weights_file)
    _zero_sidecar_sha(weights_file)
    with pytest.raises(AlconError, match="checksum mismatch"):
        load_model(weights_file)


def test_weights_sidecar_missing(weights_file: Path) -> None:
    from alcon.errors import AlconError
    from alcon.learning.weights import load_model, sidecar_path

    sidecar_path(weights_file).unlink()
    with pytest.raises(AlconError, match="sidecar"):
        load_model(weights_file)


def test_corrupt_weights_with_a_matching_sidecar(weights_file: Path) -> None:
    from alcon.errors import AlconError
    from alcon.learning.weights import load_model, sidecar_path

    """File and sidecar replaced together: the checksum passes, the parse must still refuse."""
    garbage = b"\0" * 64
    weights_file.write_bytes(garbage)
    side = sidecar_path(weights_file)
    doc = json.loads(side.read_text())
    doc["sha256"] = hashlib.sha256(garbage).hexdigest()
    side.write_text(json.dumps(doc))
    with pytest.raises(AlconError, match=str(weights_file)):
        load_model(weights_file)


# --------------------------------------------------------------------------------------------------
# (12) a semantics JSON naming a room id missing from the room image, or an object outside the map


def test_semantics_room_missing_from_room_image(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rooms = [{"id": 1, "type": "bathroom"}, {"id": 2, "type": "kitchen"}]
    yaml_path = write_map(tmp_path / "m", rooms=rooms, objects=[dict(TOILET, room=2)])
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, "w.semantics.json", "room", "2", "w.rooms.png", out=out)


def test_room_image_id_not_listed_in_semantics(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    ids = (room_pixels() == 254).astype(np.uint8) * 3
    yaml_path = write_map(tmp_path / "m", room_ids=ids)
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, "w.rooms.png", "room id 3", "not listed in 'rooms'", out=out)


def test_object_room_not_listed(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m", objects=[dict(TOILET, room=5)])
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, "w.semantics.json", "objects[0] (toilet) room 5 is not listed", out=out)


def test_object_outside_the_map(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m", objects=[dict(TOILET, center=[50.0, 1.0])])
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, "w.semantics.json", "objects[0] (toilet) centre [50.0, 1.0] lies outside the map", out=out)


def test_malformed_semantics_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path / "m")
    sem = tmp_path / "m" / "w.semantics.json"
    sem.write_text(sem.read_text()[:-10])
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(yaml_path, out))
    assert_refused(rc, err, str(sem), "malformed JSON", out=out)


# --------------------------------------------------------------------------------------------------
# (13) an output directory that is not writable (tests run as root: chmod would not stop them)


def test_output_dir_under_a_regular_file(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me\n")
    out = blocker / "sub"
    rc, _, err = run_cli(capsys, bench(good_map, out))
    assert_refused(rc, err, str(out), "not writable", "Not a directory")
    assert blocker.read_text() == "keep me\n"


def test_output_dir_is_a_regular_file(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me\n")
    rc, _, err = run_cli(capsys, bench(good_map, blocker))
    assert_refused(rc, err, str(blocker), "is not a directory")
    assert blocker.read_text() == "keep me\n"


def test_output_dir_already_holds_a_benchmark(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    """Without --resume an earlier run's outputs are left exactly as they were."""
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(good_map, out))
    assert rc == 0, err
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, _, err = run_cli(capsys, bench(good_map, out))
    assert_refused(rc, err, str(out / "episodes.sqlite"), "--resume")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_resume_with_other_options(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, bench(good_map, out))
    assert rc == 0, err
    summary = (out / "summary.json").read_bytes()
    rc, _, err = run_cli(capsys, bench(good_map, out, "--resume", "--seed", "7"))
    assert_refused(rc, err, str(out / "episodes.sqlite"), "other options")
    assert (out / "summary.json").read_bytes() == summary


@pytest.mark.parametrize("content", [b"this is not a database\n" * 10, b""], ids=["garbage", "empty"])
def test_resume_from_a_corrupt_episodes_db(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path, content: bytes) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "episodes.sqlite").write_bytes(content)
    rc, _, err = run_cli(capsys, bench(good_map, out, "--resume"))
    if content:
        assert_refused(rc, err, str(out / "episodes.sqlite"), "not an alcon episodes database")
        assert not (out / "summary.json").exists()
    else:  # an empty file is an empty sqlite database: the run starts afresh
        assert rc == 0, err


def test_resume_from_a_foreign_sqlite_db(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path) -> None:
    import sqlite3

    out = tmp_path / "out"
    out.mkdir()
    with sqlite3.connect(out / "episodes.sqlite") as db:
        db.execute("CREATE TABLE episodes (episode INTEGER, planner TEXT)")
    rc, _, err = run_cli(capsys, bench(good_map, out, "--resume"))
    assert_refused(rc, err, str(out / "episodes.sqlite"), "not an alcon episodes database", "missing column")
    assert not (out / "summary.json").exists()


# --------------------------------------------------------------------------------------------------
# (14) a planner module that is missing, broken or takes a shipped name; and the waypoint module's
# maps, candidates and poses, refused with a line that names the fix (SPEC §14)


@pytest.mark.parametrize(("text", "fragment"), [
    (None, "no such planner module file"),
    ("import numpy as np\nnp.nonexistent_function()\n", "the planner module does not import: AttributeError"),
    ("from alcon.planners.geometric import RandomFrontier\n\n\nclass Mine(RandomFrontier):\n    name = 'rf'\n",
     "planner class Mine is named 'rf', the name of a shipped planner"),
], ids=["missing", "broken", "shipped name"])
def test_bad_planner_module(capsys: pytest.CaptureFixture[str], tmp_path: Path, good_map: Path, text: str | None, fragment: str) -> None:
    from alcon.planners import registry

    module = tmp_path / "mine.py"
    if text is not None:
        module.write_text(text)
    out = tmp_path / "out"
    before = dict(registry.PLANNERS)
    rc, _, err = run_cli(capsys, bench(good_map, out, "--planner-module", str(module)))
    assert_refused(rc, err, str(module), fragment, out=out)
    assert registry.PLANNERS == before


def _waypoint_refusal(call: Any) -> str:
    from alcon.errors import AlconError

    with pytest.raises(AlconError) as err:
        call()
    assert "\n" not in str(err.value)
    return str(err.value)


def test_rosmap_of_float_data_is_refused_with_the_conversion() -> None:
    from alcon.world.map_io import RosMap

    line = _waypoint_refusal(lambda: RosMap(data=np.full((4, 4), 0.5), resolution=0.1, origin=(0.0, 0.0, 0.0)))
    assert line.startswith("RosMap data must be int8 occupancy (-1 unknown, 0..100), got float64: convert it first, e.g. np.where(")


def test_waypoint_module_refuses_what_is_not_a_map_a_candidate_list_or_radians(tmp_path: Path, good_map: Path) -> None:
    from types import SimpleNamespace

    from alcon import Candidate, WaypointPlanner, read_ros_map

    prior = read_ros_map(good_map)
    toilet = Candidate(x=4.5, y=4.5, label="toilet", k_m=1.0)
    wp = WaypointPlanner("nf")
    line = _waypoint_refusal(lambda: wp.start(str(good_map), [toilet]))
    assert line == f"the prior map is a path ({good_map}), not an occupancy grid: read it with alcon.read_ros_map"
    line = _waypoint_refusal(lambda: wp.start(prior, {"x": 4.5, "y": 4.5, "label": "toilet", "k_m": 1.0}))  # type: ignore[arg-type]
    assert line == "candidates must be a list of Candidate, got a dict: pass [Candidate(**it)]"
    floats = SimpleNamespace(data=prior.data / 100.0, resolution=prior.resolution, origin=prior.origin)
    assert "got float64: convert it first" in _waypoint_refusal(lambda: wp.start(floats, [toilet]))
    wp.start(prior, [toilet])
    line = _waypoint_refusal(lambda: wp.step(prior, (4.5, 4.5, 90.0)))
    assert line == "pose yaw 90 lies outside [-2π, 2π]: radians expected (a heading in degrees? multiply by π/180)"
    assert wp.step(prior, (4.5, 4.5, math.pi / 2)).reason in ("frontier", "done")
