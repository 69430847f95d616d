"""The trajectory files beside a map YAML: exact round trip and one-line refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.world.trajectory import (
    Trajectory,
    read_trajectory,
    scans_npz,
    scans_path,
    trajectory_csv,
    trajectory_path,
)

TRAJ = Trajectory(
    pose_xytheta=np.array([[1.0, 2.0, 0.1], [1.5, 2.0, 0.2], [1.5, 2.5, 1.0 / 3.0]]),
    odom_xytheta=np.array([[0.0, 0.0, 0.0], [0.5, 0.01, 0.1], [0.5, 0.5, 0.9]]),
    time_s=np.array([10.0, 10.2, 10.4]),
    ranges_m=np.array([[1.0, 2.0], [0.0, 80.0], [1.25, 3.5]], np.float32),
    beam_angles_rad=np.array([-0.5, 0.5]),
    max_range_m=80.0,
)


def _write(tmp_path: Path, traj: Trajectory, scans: bool = True) -> Path:
    yaml = tmp_path / "w.yaml"
    trajectory_path(yaml).write_bytes(trajectory_csv(traj))
    if scans:
        scans_path(yaml).write_bytes(scans_npz(traj))
    return yaml


def test_round_trip_is_exact(tmp_path: Path) -> None:
    yaml = _write(tmp_path, TRAJ)
    assert trajectory_path(yaml).name == "w.trajectory.csv" and scans_path(yaml).name == "w.scans.npz"
    assert trajectory_path(yaml).read_text().splitlines()[0] == "time_s,x_m,y_m,theta_rad,odom_x_m,odom_y_m,odom_theta_rad"
    back = read_trajectory(yaml)
    assert back is not None and back.n_poses == 3
    for name in ("pose_xytheta", "odom_xytheta", "time_s", "ranges_m", "beam_angles_rad"):
        np.testing.assert_array_equal(getattr(back, name), getattr(TRAJ, name))
    assert back.ranges_m is not None and back.ranges_m.dtype == np.float32 and back.max_range_m == 80.0
    np.testing.assert_allclose(back.cumulative_m(), [0.0, 0.5, 1.0])


def test_no_files_no_trajectory_and_poses_without_scans(tmp_path: Path) -> None:
    assert read_trajectory(tmp_path / "plain.yaml") is None
    back = read_trajectory(_write(tmp_path, TRAJ, scans=False))
    assert back is not None and back.ranges_m is None and back.max_range_m is None


def test_bad_files_are_refused_with_the_line(tmp_path: Path) -> None:
    yaml = _write(tmp_path, TRAJ)
    csv = trajectory_path(yaml)
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(["t,x,y"] + lines[1:]) + "\n")
    with pytest.raises(AlconError, match=r"w\.trajectory\.csv: line 1 must be the header"):
        read_trajectory(yaml)
    csv.write_text("\n".join(lines[:2] + ["10.4,1.5,2.5,x,0,0,0"]) + "\n")
    with pytest.raises(AlconError, match="line 3: not a number"):
        read_trajectory(yaml)
    csv.write_text("\n".join(lines[:2] + ["10.4,1.5,2.5"]) + "\n")
    with pytest.raises(AlconError, match="line 3: 3 fields, expected 7"):
        read_trajectory(yaml)
    csv.write_text("\n".join(lines[:2] + ["10.4,1.5,nan,0,0,0,0"]) + "\n")
    with pytest.raises(AlconError, match="line 3: numbers must be finite"):
        read_trajectory(yaml)
    csv.write_text("\n".join(lines[:3]) + "\n")  # two poses, the scans file holds three
    with pytest.raises(AlconError, match=r"w\.scans\.npz: ranges_m must be float32 \(poses, beams\) with 2 poses"):
        read_trajectory(yaml)
    scans_path(yaml).write_bytes(b"not a zip")
    with pytest.raises(AlconError, match="cannot read scans file"):
        read_trajectory(yaml)
