"""A hand-made CARMEN log of a rectangular room, made into a workspace folder and loaded back."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from alcon.cli import main
from alcon.errors import AlconError
from alcon.world.carmen import read_carmen_log
from alcon.world.catalog import open_workspace
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN
from alcon.world.loader import find_workspaces
from alcon.world.log_workspace import log_name, route_mask, true_map, write_log_workspace

# The room's walls stand at x = ±4.05 m and y = ±3.05 m of the log frame: cell centres of the
# map, so no range rounding moves a hit into a neighbouring cell.
HALF_X, HALF_Y = 4.05, 3.05
# The robot drives along y = 0.05 from x = -0.95 to 1.05 facing +x, then back facing -x (cell
# centres again, so that no pose lies on a cell edge).
LEG = -0.95 + 0.25 * np.arange(9)
POSES = [(x, 0.05, 0.0) for x in LEG] + [(x, 0.05, math.pi) for x in LEG[::-1]]
ANGLES = np.radians(np.arange(181) - 90.0)  # FLASER, 181 beams: 1° from -90° (CARMEN's guess)
NO_RETURN = 81.91
"""The SICK's "no return", written for the first scan's first beam: the max range is 80 m."""


def _ranges(x: float, y: float, theta: float) -> np.ndarray:
    a = theta + ANGLES
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (HALF_X - x) / c, np.where(c < -1e-12, (-HALF_X - x) / c, np.inf))
        ty = np.where(s > 1e-12, (HALF_Y - y) / s, np.where(s < -1e-12, (-HALF_Y - y) / s, np.inf))
    return np.minimum(tx, ty)


def _log_text(poses: list[tuple[float, float, float]] = POSES) -> str:
    lines = ["# hand-made", "PARAM robot_front_laser_max 81.91 nohost 0"]
    for i, (x, y, theta) in enumerate(poses):
        ranges = _ranges(x, y, theta)
        if i == 0:
            ranges[0] = NO_RETURN
        r = " ".join(f"{v:.2f}" for v in ranges)
        # the odometry pose drifts 1 cm per scan along y; times 0.2 s apart
        lines.append(f"FLASER 181 {r} {x:.4f} {y:.4f} {theta:.6f} {x:.4f} {y + 0.01 * i:.4f} {theta:.6f} "
                     f"{100 + 0.2 * i:.2f} host {100 + 0.2 * i:.2f}")
        lines.append(f"ODOM {x} {y} {theta} 0 0 0 {100 + 0.2 * i:.2f} host 0")
    return "\n".join(lines) + "\n"


@pytest.fixture()
def room_log(tmp_path: Path) -> Path:
    path = tmp_path / "room-corrected.log.gz"
    path.write_bytes(gzip.compress(_log_text().encode()))
    return path


def test_log_names() -> None:
    assert log_name("a/intel-corrected.log.gz") == "intel-corrected"
    assert log_name("b.clf") == "b" and log_name("c.log") == "c" and log_name("d.txt") == "d.txt"


def test_from_log_then_load_it_as_a_workspace(room_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "ws" / "room"
    result = write_log_workspace(room_log, out)
    names = sorted(p.name for p in out.iterdir())
    assert names == [f"room-corrected.{ext}" for ext in ("pgm", "scans.npz", "semantics.json", "trajectory.csv", "yaml")]
    assert result.yaml_path == out / "room-corrected.yaml" and result.n_scans == 18
    assert result.travel_m == pytest.approx(4.0)
    assert find_workspaces([tmp_path / "ws"]) == [result.yaml_path]

    ws = open_workspace(str(result.yaml_path))
    # Known cells: x in [-4.1, 4.1) and y in [-3.1, 3.1) of the log, 82 x 62 cells, plus 1 m of
    # unknown on each side; the map is the log frame shifted by (4.1 + 1, 3.1 + 1) m.
    assert ws.grid.shape == (82, 102) and ws.grid.frame.origin_xy == (0.0, 0.0)
    assert "map x = log x + 5.1 m, map y = log y + 4.1 m" in ws.source
    cells = ws.grid.cells
    assert (cells[:10] == UNKNOWN).all() and (cells[:, -10:] == UNKNOWN).all()
    assert cells[41, 10] == OCCUPIED and cells[41, 91] == OCCUPIED  # the walls at x = -4.05 and 4.05 m
    assert cells[10, 51] == OCCUPIED and cells[71, 51] == OCCUPIED  # the walls at y = -3.05 and 3.05 m
    assert (cells[41, 41:62] == FREE).all()  # the robot's route, which no furniture covers
    assert ws.rooms == () and ws.room_ids is None

    traj = ws.trajectory
    assert traj is not None and traj.n_poses == 18
    want = np.array(POSES) + [5.1, 4.1, 0.0]
    np.testing.assert_allclose(traj.pose_xytheta, want, atol=1e-6)
    np.testing.assert_allclose(traj.odom_xytheta[:, 1], 0.05 + 0.01 * np.arange(18), atol=1e-9)  # as logged, unshifted
    np.testing.assert_allclose(traj.time_s, 100 + 0.2 * np.arange(18))
    assert traj.ranges_m is not None and traj.ranges_m.shape == (18, 181) and traj.max_range_m == 80.0
    np.testing.assert_allclose(traj.ranges_m[0, 1:], np.round(_ranges(*POSES[0]), 2)[1:], atol=1e-6)
    assert traj.ranges_m[0, 0] == np.float32(NO_RETURN)

    # Furnished once, when written: the sidecar says so, and loading furnishes nothing more.
    assert ws.meta == {"furnished": True} and len(ws.objects) >= 1
    assert open_workspace(str(result.yaml_path), None).objects == ws.objects
    clear = route_mask(ws.grid.frame, traj.pose_xytheta[:, :2], 0.3)
    for obj in ws.objects:
        obj_cells = ws.object_cells(obj)
        assert obj.room is None
        assert not clear[obj_cells[:, 0], obj_cells[:, 1]].any()
        if obj.solid:
            assert (cells[obj_cells[:, 0], obj_cells[:, 1]] == OCCUPIED).all()


def test_true_map_of_the_room(room_log: Path) -> None:
    grid, shift = true_map(read_carmen_log(room_log))
    assert grid.shape == (82, 102) and shift == pytest.approx((5.1, 4.1))
    cells = grid.cells
    inside = np.zeros(cells.shape, bool)
    inside[10:72, 10:92] = True  # the walls' cells and what they enclose
    assert (cells[~inside] == UNKNOWN).all()
    assert (cells[41, 11:91] == FREE).all() and cells[41, 10] == cells[41, 91] == OCCUPIED
    assert (cells[11:71, 11:91] == FREE).mean() > 0.97
    walls = np.zeros(cells.shape, bool)
    walls[[10, 71], 10:92] = walls[10:72, [10, 91]] = True
    assert not (cells[~walls] == OCCUPIED).any() and (cells[walls] == OCCUPIED).mean() > 0.9


def test_writing_again_into_the_folder_gives_the_same_files(room_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "room"
    write_log_workspace(room_log, out)
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    write_log_workspace(room_log, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["room", "room-corrected.log.gz"]


def test_route_mask_is_the_band_around_the_polyline() -> None:
    from alcon.world.grid import GridFrame

    frame = GridFrame((5, 10), 0.1, (0.0, 0.0))
    mask = route_mask(frame, np.array([[0.25, 0.25], [0.75, 0.25]]), 0.1)
    want = np.zeros((5, 10), bool)
    want[2, 2:8] = True  # the segment's own cells, x in [0.2, 0.8)
    want[2, 1] = want[2, 8] = True  # and the cells 0.1 m beyond its ends and beside it
    want[1, 2:8] = want[3, 2:8] = True
    np.testing.assert_array_equal(mask, want)


def test_a_bad_log_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = _log_text()
    bad = tmp_path / "bad.log"
    bad.write_text(text.rsplit(" ", 20)[0] + "\n")  # the last FLASER line cut short
    out = tmp_path / "out" / "bad"
    with pytest.raises(AlconError, match=r"bad\.log: line 37: FLASER line is truncated"):
        write_log_workspace(bad, out)
    assert not (tmp_path / "out").exists()
    assert main(["maps", "from-log", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "line 37: FLASER line is truncated" in err
    assert not (tmp_path / "out").exists()
    empty = tmp_path / "empty.log"
    empty.write_text("PARAM a 1 h 0\n")
    assert main(["maps", "from-log", str(empty), "--out", str(out)]) == 2
    assert "no FLASER or ROBOTLASER1 line" in capsys.readouterr().err


def test_cli_from_log(room_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    assert main(["maps", "from-log", str(room_log), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out / 'room-corrected.yaml'}") and "102 x 82 cells" in printed
    assert main(["maps", "show", str(out / "room-corrected.yaml")]) == 0
    assert "102 x 82 cells" in capsys.readouterr().out
