"""CARMEN laser logs (the Radish format): ``FLASER`` and ``ROBOTLASER1`` lines read into arrays (SPEC §4.3).

One message per line, fields separated by white space; every line ends with ``ipc_timestamp
ipc_hostname logger_timestamp``. The two laser messages read here:

* ``FLASER n r_1 … r_n x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp``
  (the old front-laser message). It carries no beam geometry, so CARMEN's own guess is used
  (``carmen_laser_guess_angle_increment``): the first beam at -90°, 1° apart for 180 or 181
  beams, 0.5° for 360 or 361, 0.25° for 400 or 401, else 180° / (n - 1). Nor does it carry a
  maximum range: CARMEN assumes 80 m and the SICK writes 81.91 m for "no return", but some logs
  (ACES) write 50 m, so the maximum range of an all-FLASER log is the smaller of 80 m and its
  largest reading [ours]. A reading at or beyond it is a beam that hit nothing.
* ``ROBOTLASER1 laser_type start_angle fov angular_resolution maximum_range accuracy
  remission_mode n r_1 … r_n m e_1 … e_m laser_x laser_y laser_theta robot_x robot_y
  robot_theta tv rv forward_safety_dist side_safety_dist turn_axis ipc_timestamp ipc_hostname
  logger_timestamp``; the geometry and maximum range are the line's own.

In a "corrected" log the first pose of a line (FLASER ``x y theta``, ROBOTLASER1 ``laser_*``) is
the laser's pose after SLAM correction: that is the scan's pose. The second one (FLASER
``odom_*``, ROBOTLASER1 ``robot_*``) is kept as the odometry pose. Times are ``ipc_timestamp``.
Every other message (``ODOM``, ``PARAM``, ``NEFF``, ``SYNC``, comments …) is skipped.

A log is read whole or refused: a laser line that is cut short, holds a field that is not a finite
number, a negative range or a beam geometry other than the first laser line's, a gzip stream that
ends early, and a log without a laser line are each one :class:`AlconError` naming the file and
the line. Fields are counted from the message name, field 0.
"""

from __future__ import annotations

import gzip
import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError

FLASER_START_ANGLE_RAD: float = -math.pi / 2
"""First beam of a FLASER scan, relative to the laser's heading (CARMEN's guess)."""

FLASER_MAX_RANGE_M: float = 80.0
"""CARMEN's assumed maximum range of a FLASER scan (``carmen_string_to_robot_laser_message_orig``)."""

FLASER_FIXED_FIELDS: int = 11
"""Fields of a FLASER line besides its ranges: the tag, n, two poses, two times and the host."""

ROBOTLASER1_FIXED_FIELDS: int = 24
"""Fields of a ROBOTLASER1 line besides its ranges and remissions."""

GEOMETRY_TOLERANCE_RAD: float = 1e-5
"""Two laser lines share a geometry when start angle and spacing agree to this (logs print 6 digits)."""

_GZIP_MAGIC = b"\x1f\x8b"


@dataclass(frozen=True, eq=False)
class LaserScans:
    """The laser scans of one log in file order, as arrays (one row per scan)."""

    pose_xytheta: NDArray[np.float64]
    """(n, 3) corrected laser pose: x (m), y (m), heading (rad), in the log's frame."""
    odom_xytheta: NDArray[np.float64]
    """(n, 3) odometry pose of the same line, in the odometry frame, as logged."""
    time_s: NDArray[np.float64]
    """(n,) ``ipc_timestamp`` of each line (s), as logged (not necessarily increasing)."""
    ranges_m: NDArray[np.float32]
    """(n, beams) ranges (m); a reading ``>= max_range_m`` hit nothing, 0 is no reading."""
    beam_angles_rad: NDArray[np.float64]
    """(beams,) beam directions relative to the laser heading, counter-clockwise."""
    max_range_m: float
    """The laser's maximum range (m), rounded to float32 like ``ranges_m`` so comparisons agree."""
    lines: NDArray[np.int64]
    """(n,) the 1-based line number of each scan in the log."""

    @property
    def n_scans(self) -> int:
        return int(self.ranges_m.shape[0])

    @property
    def n_beams(self) -> int:
        return int(self.ranges_m.shape[1])


def flaser_angle_increment_rad(n_beams: int) -> float:
    """CARMEN's guessed beam spacing of an ``n_beams`` FLASER scan (module docstring)."""
    if n_beams in (180, 181):
        return math.pi / 180.0
    if n_beams in (360, 361):
        return math.pi / 360.0
    if n_beams in (400, 401):
        return math.pi / 720.0
    return math.pi / max(n_beams - 1, 1)


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    """``(line number, text)`` of a plain or gzip-compressed log; a damaged stream is refused."""
    try:
        with path.open("rb") as f:
            gz = f.read(2) == _GZIP_MAGIC
    except FileNotFoundError:
        raise AlconError("log file not found", source=path) from None
    except IsADirectoryError:
        raise AlconError("is a folder, not a log file", source=path) from None
    except OSError as exc:
        raise AlconError(f"cannot read log file ({exc.strerror or exc.__class__.__name__})", source=path) from None
    number = 0
    try:
        with (gzip.open(path, "rb") if gz else path.open("rb")) as f:
            for raw in f:
                number += 1
                yield number, raw.decode("utf-8", errors="replace")
    except EOFError:
        raise AlconError(f"line {number + 1}: truncated: the gzip stream ends early", source=path) from None
    except (gzip.BadGzipFile, zlib.error) as exc:
        raise AlconError(f"line {number + 1}: corrupt gzip data ({exc})", source=path) from None
    except OSError as exc:
        raise AlconError(f"line {number + 1}: cannot read log file ({exc.strerror or exc})", source=path) from None


class _Line:
    """The fields of one laser line, with one-line refusals that name the line."""

    def __init__(self, path: Path, number: int, fields: list[str]) -> None:
        self.path, self.number, self.fields, self.tag = path, number, fields, fields[0]

    def fail(self, problem: str) -> AlconError:
        return AlconError(f"line {self.number}: {self.tag} {problem}", source=self.path)

    def need(self, count: int) -> None:
        got = len(self.fields)
        if got < count:
            raise self.fail(f"line is truncated: {got} fields, expected {count}")
        if got > count:
            raise self.fail(f"line has {got} fields, expected {count}")

    def have(self, count: int) -> None:
        if len(self.fields) < count:
            raise self.fail(f"line is truncated: {len(self.fields)} fields, expected at least {count}")

    def count(self, i: int, what: str, minimum: int = 0) -> int:
        self.have(i + 1)
        text = self.fields[i]
        try:
            value = int(text)
        except ValueError:
            raise self.fail(f"field {i} ({what}) must be a whole number, got {text[:20]!r}") from None
        if value < minimum:
            raise self.fail(f"field {i} ({what}) must be at least {minimum}, got {value}")
        return value

    def numbers(self, start: int, stop: int, what: str) -> NDArray[np.float64]:
        try:
            values = np.array(self.fields[start:stop], dtype=np.float64)
        except ValueError:
            values = np.full(stop - start, np.nan)
            for i in range(start, stop):
                try:
                    values[i - start] = float(self.fields[i])
                except ValueError:
                    raise self.fail(f"field {i} ({what}) is not a number: {self.fields[i][:20]!r}") from None
        bad = ~np.isfinite(values)
        if bad.any():
            i = start + int(np.flatnonzero(bad)[0])
            raise self.fail(f"field {i} ({what}) must be finite, got {self.fields[i]!r}")
        return values

    def ranges(self, values: NDArray[np.float64], start: int) -> NDArray[np.float64]:
        """``values`` (the fields from ``start`` on), refused if one is negative."""
        negative = values < 0
        if negative.any():
            i = int(np.flatnonzero(negative)[0])
            raise self.fail(f"field {start + i} (range {i}) is negative: {values[i]:g}")
        return values


@dataclass
class _Scan:
    number: int
    tag: str
    pose: NDArray[np.float64]
    odom: NDArray[np.float64]
    time_s: float
    ranges: NDArray[np.float64]
    start_rad: float
    step_rad: float
    max_range_m: float | None


def _flaser(line: _Line) -> _Scan:
    n = line.count(1, "beam count", minimum=1)
    line.need(n + FLASER_FIXED_FIELDS)
    values = line.numbers(2, n + 9, "range, pose or ipc_timestamp")  # one conversion: the hot path
    line.numbers(n + 10, n + 11, "logger_timestamp")
    ranges = line.ranges(values[:n], 2)
    return _Scan(line.number, line.tag, values[n : n + 3], values[n + 3 : n + 6], float(values[n + 6]), ranges,
                 FLASER_START_ANGLE_RAD, flaser_angle_increment_rad(n), None)


def _robotlaser(line: _Line) -> _Scan:
    line.have(9)
    config = line.numbers(2, 7, "laser configuration")  # start, fov, resolution, max range, accuracy
    line.count(1, "laser_type")
    line.count(7, "remission_mode")
    start, step, max_range = float(config[0]), float(config[2]), float(config[3])
    if step <= 0:
        raise line.fail(f"field 4 (angular_resolution) must be positive, got {step:g}")
    if max_range <= 0:
        raise line.fail(f"field 5 (maximum_range) must be positive, got {max_range:g}")
    n = line.count(8, "beam count", minimum=1)
    ranges = line.ranges(line.numbers(9, 9 + n, "range"), 9)
    m = line.count(9 + n, "remission count")
    line.need(n + m + ROBOTLASER1_FIXED_FIELDS)
    k = 10 + n
    line.numbers(k, k + m, "remission")
    k += m
    poses = line.numbers(k, k + 6, "pose")
    line.numbers(k + 6, k + 11, "velocity and safety")
    times = line.numbers(k + 11, k + 12, "ipc_timestamp")
    line.numbers(k + 13, k + 14, "logger_timestamp")
    return _Scan(line.number, line.tag, poses[:3], poses[3:], float(times[0]), ranges, start, step, max_range)


_READERS = {"FLASER": _flaser, "ROBOTLASER1": _robotlaser}


def _describe(scan: _Scan) -> str:
    return (f"{scan.ranges.size} beams from {math.degrees(scan.start_rad):g}° "
            f"by {math.degrees(scan.step_rad):.4g}°")


def read_carmen_log(path: str | Path) -> LaserScans:
    """The ``FLASER`` and ``ROBOTLASER1`` scans of a CARMEN log (plain or gzip), in file order.

    All laser lines of a log must share one beam geometry (count, start angle and spacing) and,
    for ROBOTLASER1, one maximum range; FLASER lines take the ROBOTLASER1 lines' maximum range when
    the log has both. Refusals: see the module docstring.
    """
    path = Path(path)
    scans: list[_Scan] = []
    total = 0
    for number, text in _lines(path):
        total = number
        fields = text.split()
        if not fields:
            continue
        reader = _READERS.get(fields[0])
        if reader is None:
            continue
        scan = reader(_Line(path, number, fields))
        if scans:
            first = scans[0]
            same = (scan.ranges.size == first.ranges.size
                    and abs(scan.start_rad - first.start_rad) <= GEOMETRY_TOLERANCE_RAD
                    and abs(scan.step_rad - first.step_rad) <= GEOMETRY_TOLERANCE_RAD)
            if not same:
                raise AlconError(
                    f"line {number}: {scan.tag} has {_describe(scan)}, line {first.number} had {_describe(first)}; "
                    "a log must hold one laser geometry", source=path)
        scans.append(scan)
    if not scans:
        raise AlconError(f"no FLASER or ROBOTLASER1 line in its {total} lines: not a CARMEN laser log", source=path)
    robot = [s for s in scans if s.max_range_m is not None]
    for s in robot:
        if s.max_range_m != robot[0].max_range_m:
            raise AlconError(
                f"line {s.number}: ROBOTLASER1 maximum_range {s.max_range_m:g} m, line {robot[0].number} had "
                f"{robot[0].max_range_m:g} m; a log must hold one laser geometry", source=path)
    ranges = np.stack([s.ranges for s in scans]).astype(np.float32)
    if robot:
        max_range = float(np.float32(robot[0].max_range_m))
    else:
        max_range = float(min(np.float32(FLASER_MAX_RANGE_M), ranges.max()))
    first = scans[0]
    n = first.ranges.size
    return LaserScans(
        pose_xytheta=np.stack([s.pose for s in scans]),
        odom_xytheta=np.stack([s.odom for s in scans]),
        time_s=np.array([s.time_s for s in scans], dtype=np.float64),
        ranges_m=ranges,
        beam_angles_rad=first.start_rad + first.step_rad * np.arange(n, dtype=np.float64),
        max_range_m=max_range,
        lines=np.array([s.number for s in scans], dtype=np.int64),
    )
