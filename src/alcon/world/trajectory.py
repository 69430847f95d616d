"""The route a log workspace was recorded along, and its two files beside the map YAML (SPEC §4.3).

A log workspace (:mod:`alcon.world.log_workspace`) keeps the log's trajectory, the earlier
traversal of SPEC §4.1, beside ``NAME.yaml``:

* ``NAME.trajectory.csv``: a header row ``time_s,x_m,y_m,theta_rad,odom_x_m,odom_y_m,odom_theta_rad``
  then one row per laser scan, in log order. ``x_m, y_m, theta_rad`` is the corrected laser pose
  in the map frame (metres, radians; the frame of the YAML's origin); ``odom_*`` is the odometry
  pose as logged, in the odometry's own frame (only its increments mean anything); ``time_s`` is
  the log's timestamp. Numbers are written so that they read back exactly.
* ``NAME.scans.npz`` (optional): the scans taken at those poses, for priors that re-integrate them:
  ``ranges_m`` float32 ``(n, beams)`` (a range ``>= max_range_m`` hit nothing, 0 is no reading),
  ``beam_angles_rad`` float64 ``(beams,)`` relative to the laser heading, counter-clockwise, and
  ``max_range_m`` (a float64 scalar).

A map YAML without ``NAME.trajectory.csv`` (every floor plan) has no trajectory. A bad file is one
:class:`AlconError` naming it (and the line, for the CSV).
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError

TRAJECTORY_SUFFIX: str = ".trajectory.csv"
SCANS_SUFFIX: str = ".scans.npz"
CSV_COLUMNS: tuple[str, ...] = ("time_s", "x_m", "y_m", "theta_rad", "odom_x_m", "odom_y_m", "odom_theta_rad")
_SCAN_KEYS: frozenset[str] = frozenset({"ranges_m", "beam_angles_rad", "max_range_m"})


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The poses (and optionally the laser scans) of a recorded route, in log order."""

    pose_xytheta: NDArray[np.float64]
    """(n, 3) corrected laser pose: x (m), y (m), heading (rad), in the map frame."""
    odom_xytheta: NDArray[np.float64]
    """(n, 3) odometry pose as logged, in the odometry frame."""
    time_s: NDArray[np.float64]
    """(n,) timestamps (s) as logged."""
    ranges_m: NDArray[np.float32] | None = None
    """(n, beams) the scan taken at each pose, or None when the workspace keeps no scans."""
    beam_angles_rad: NDArray[np.float64] | None = None
    """(beams,) beam directions relative to the laser heading, or None without scans."""
    max_range_m: float | None = None
    """The laser's maximum range (m), or None without scans."""

    @property
    def n_poses(self) -> int:
        return int(self.pose_xytheta.shape[0])

    def cumulative_m(self) -> NDArray[np.float64]:
        """(n,) distance travelled along the poses from the first one (m)."""
        step = np.hypot(*np.diff(self.pose_xytheta[:, :2], axis=0).T)
        return np.concatenate([[0.0], np.cumsum(step)])


def trajectory_path(path_to_yaml: str | Path) -> Path:
    """``NAME.trajectory.csv`` beside ``NAME.yaml``."""
    path = Path(path_to_yaml)
    return path.with_name(path.stem + TRAJECTORY_SUFFIX)


def scans_path(path_to_yaml: str | Path) -> Path:
    """``NAME.scans.npz`` beside ``NAME.yaml``."""
    path = Path(path_to_yaml)
    return path.with_name(path.stem + SCANS_SUFFIX)


def trajectory_csv(traj: Trajectory) -> bytes:
    """The ``NAME.trajectory.csv`` bytes of ``traj`` (``repr`` floats read back exactly)."""
    table = np.column_stack([traj.time_s, traj.pose_xytheta, traj.odom_xytheta])
    lines = [",".join(CSV_COLUMNS)] + [",".join(repr(float(v)) for v in row) for row in table]
    return ("\n".join(lines) + "\n").encode("ascii")


def scans_npz(traj: Trajectory) -> bytes:
    """The ``NAME.scans.npz`` bytes of ``traj``'s scans (it must have them)."""
    if traj.ranges_m is None or traj.beam_angles_rad is None or traj.max_range_m is None:
        raise ValueError("trajectory has no scans")
    buf = io.BytesIO()
    np.savez_compressed(
        buf, ranges_m=np.asarray(traj.ranges_m, dtype=np.float32),
        beam_angles_rad=np.asarray(traj.beam_angles_rad, dtype=np.float64), max_range_m=np.float64(traj.max_range_m),
    )
    return buf.getvalue()


def _read_csv(path: Path) -> NDArray[np.float64]:
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise AlconError(f"cannot read trajectory ({exc.__class__.__name__})", source=path) from None
    lines = text.splitlines()
    if not lines or lines[0].strip() != ",".join(CSV_COLUMNS):
        raise AlconError(f"line 1 must be the header {','.join(CSV_COLUMNS)}", source=path)
    rows: list[list[float]] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(CSV_COLUMNS):
            raise AlconError(f"line {number}: {len(fields)} fields, expected {len(CSV_COLUMNS)}", source=path)
        try:
            row = [float(f) for f in fields]
        except ValueError:
            raise AlconError(f"line {number}: not a number in {line[:60]!r}", source=path) from None
        if not all(math.isfinite(v) for v in row):
            raise AlconError(f"line {number}: numbers must be finite, got {line[:60]!r}", source=path)
        rows.append(row)
    if not rows:
        raise AlconError("trajectory holds no pose", source=path)
    return np.array(rows, dtype=np.float64)


def _read_scans(path: Path, n_poses: int) -> tuple[NDArray[np.float32], NDArray[np.float64], float]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            if set(npz.files) != _SCAN_KEYS:
                raise AlconError(f"scans file must hold exactly {sorted(_SCAN_KEYS)}, got {sorted(npz.files)}", source=path)
            ranges, angles, max_range = npz["ranges_m"], npz["beam_angles_rad"], npz["max_range_m"]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise AlconError(f"cannot read scans file ({exc.__class__.__name__})", source=path) from None
    if ranges.dtype != np.float32 or ranges.ndim != 2 or ranges.shape[0] != n_poses:
        raise AlconError(f"ranges_m must be float32 (poses, beams) with {n_poses} poses, got {ranges.dtype} {ranges.shape}", source=path)
    if angles.ndim != 1 or angles.shape[0] != ranges.shape[1] or not np.isfinite(angles).all():
        raise AlconError(f"beam_angles_rad must be {ranges.shape[1]} finite angles, got shape {angles.shape}", source=path)
    if max_range.shape != () or not np.isfinite(max_range) or float(max_range) <= 0:
        raise AlconError(f"max_range_m must be one positive number, got {max_range!r}", source=path)
    if not np.all(np.isfinite(ranges) & (ranges >= 0)):
        raise AlconError("ranges_m must be finite and >= 0", source=path)
    return ranges, angles.astype(np.float64), float(max_range)


def read_trajectory(path_to_yaml: str | Path) -> Trajectory | None:
    """The trajectory beside a map YAML (with its scans when ``NAME.scans.npz`` is there), or None."""
    csv = trajectory_path(path_to_yaml)
    if not csv.exists():
        return None
    table = _read_csv(csv)
    pose, odom, time_s = (np.ascontiguousarray(table[:, cols]) for cols in (slice(1, 4), slice(4, 7), 0))
    npz = scans_path(path_to_yaml)
    if not npz.exists():
        return Trajectory(pose_xytheta=pose, odom_xytheta=odom, time_s=time_s)
    ranges, angles, max_range = _read_scans(npz, table.shape[0])
    return Trajectory(pose_xytheta=pose, odom_xytheta=odom, time_s=time_s,
                      ranges_m=ranges, beam_angles_rad=angles, max_range_m=max_range)
