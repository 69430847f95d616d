"""The CARMEN log reader on small hand-written logs: known numbers, and every refusal with its line."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.world.carmen import flaser_angle_increment_rad, read_carmen_log

# Line 1 comment, 2 PARAM, 3 ODOM, 4 FLASER, 5 NEFF, 6 ROBOTLASER1, 7 blank, 8 FLASER.
# Five beams: FLASER's guessed spacing is 180° / 4 = 45° from -90°, the ROBOTLASER1 line says so too.
FLASER_4 = "FLASER 5 1.00 2.50 10.0 0.00 3.25 1.5 -2.0 0.1 1.4 -1.9 0.2 100.5 host 100.6"
ROBOTLASER_6 = (
    "ROBOTLASER1 0 -1.5707963 3.1415927 0.7853982 10.0 0.01 0 5 4.0 4.5 10.0 5.0 5.5 2 0.7 0.8 "
    "2.0 -1.0 0.5 2.1 -1.1 0.6 0.3 0.0 1.0 0.5 0.0 101.25 host 101.3"
)
FLASER_8 = "FLASER 5 0.5 0.6 0.7 0.8 0.9 3.0 -0.5 1.0 3.1 -0.4 1.1 102.0 host 102.1"
LOG = "\n".join([
    "# message formats defined: PARAM SYNC ODOM FLASER",
    "PARAM robot_front_laser_max 80.0 nohost 0",
    "ODOM 0 0 0 0 0 0 99.0 host 99.0",
    FLASER_4,
    "NEFF 12.5",
    ROBOTLASER_6,
    "",
    FLASER_8,
]) + "\n"


def _write(tmp_path: Path, text: str, name: str = "t.log") -> Path:
    path = tmp_path / name
    if name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def test_flaser_and_robotlaser_lines_give_known_numbers(tmp_path: Path) -> None:
    scans = read_carmen_log(_write(tmp_path, LOG))
    assert scans.n_scans == 3 and scans.n_beams == 5
    np.testing.assert_array_equal(scans.lines, [4, 6, 8])
    np.testing.assert_allclose(scans.beam_angles_rad, np.radians([-90, -45, 0, 45, 90]), atol=1e-12)
    np.testing.assert_allclose(scans.pose_xytheta, [[1.5, -2.0, 0.1], [2.0, -1.0, 0.5], [3.0, -0.5, 1.0]])
    np.testing.assert_allclose(scans.odom_xytheta, [[1.4, -1.9, 0.2], [2.1, -1.1, 0.6], [3.1, -0.4, 1.1]])
    np.testing.assert_allclose(scans.time_s, [100.5, 101.25, 102.0])
    assert scans.ranges_m.dtype == np.float32
    np.testing.assert_allclose(scans.ranges_m, [[1, 2.5, 10, 0, 3.25], [4, 4.5, 10, 5, 5.5], [0.5, 0.6, 0.7, 0.8, 0.9]],
                               rtol=1e-7)
    assert scans.max_range_m == 10.0  # the ROBOTLASER1 line's, which the FLASER lines take


def test_gzip_log_reads_the_same(tmp_path: Path) -> None:
    plain = read_carmen_log(_write(tmp_path, LOG))
    packed = read_carmen_log(_write(tmp_path, LOG, "t.log.gz"))
    for a, b in ((plain.pose_xytheta, packed.pose_xytheta), (plain.ranges_m, packed.ranges_m), (plain.time_s, packed.time_s)):
        np.testing.assert_array_equal(a, b)


def test_flaser_only_max_range_and_beam_spacing(tmp_path: Path) -> None:
    # ACES writes 50 m for "no return", the SICK 81.91 m: the max range is min(80 m, largest reading).
    aces = "FLASER 3 1.0 50 2.0 0 0 0 0 0 0 1.0 h 1.0\n"
    sick = "FLASER 3 1.0 81.91 2.0 0 0 0 0 0 0 1.0 h 1.0\n"
    assert read_carmen_log(_write(tmp_path, aces)).max_range_m == 50.0
    assert read_carmen_log(_write(tmp_path, sick)).max_range_m == 80.0
    assert flaser_angle_increment_rad(180) == flaser_angle_increment_rad(181) == pytest.approx(math.radians(1))
    assert flaser_angle_increment_rad(360) == pytest.approx(math.radians(0.5))
    assert flaser_angle_increment_rad(401) == pytest.approx(math.radians(0.25))
    assert flaser_angle_increment_rad(5) == pytest.approx(math.radians(45))


def _refusal(tmp_path: Path, text: str, name: str = "bad.log") -> str:
    path = _write(tmp_path, text, name)
    with pytest.raises(AlconError) as info:
        read_carmen_log(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": ") and "\n" not in message
    return message


def test_truncated_line_is_refused_with_its_line_number(tmp_path: Path) -> None:
    cut = FLASER_8.rsplit(" ", 4)[0]  # the last line lost its last four fields
    message = _refusal(tmp_path, LOG.replace(FLASER_8, cut))
    assert "line 8: FLASER line is truncated: 12 fields, expected 16" in message
    message = _refusal(tmp_path, LOG.replace(ROBOTLASER_6, ROBOTLASER_6.rsplit(" ", 10)[0]))
    assert "line 6: ROBOTLASER1 line is truncated" in message
    assert "line 4: FLASER line has 17 fields, expected 16" in _refusal(tmp_path, LOG.replace(FLASER_4, FLASER_4 + " 7"))


def test_truncated_gzip_stream_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "cut.log.gz"
    path.write_bytes(gzip.compress((LOG * 50).encode())[:-40])
    with pytest.raises(AlconError, match=r"cut\.log\.gz: line \d+: truncated: the gzip stream ends early"):
        read_carmen_log(path)


def test_bad_numbers_are_refused_with_their_line_and_field(tmp_path: Path) -> None:
    assert "line 4: FLASER field 3 (range, pose or ipc_timestamp) is not a number: '2.50x'" in _refusal(
        tmp_path, LOG.replace(FLASER_4, FLASER_4.replace(" 2.50 ", " 2.50x ")))
    assert "line 4: FLASER field 9 (range, pose or ipc_timestamp) must be finite, got 'nan'" in _refusal(
        tmp_path, LOG.replace(FLASER_4, FLASER_4.replace(" 0.1 1.4", " nan 1.4")))
    assert "line 4: FLASER field 1 (beam count) must be a whole number, got 'five'" in _refusal(
        tmp_path, LOG.replace("FLASER 5 1.00", "FLASER five 1.00"))
    assert "line 8: FLASER field 2 (range 0) is negative: -0.5" in _refusal(
        tmp_path, LOG.replace("FLASER 5 0.5", "FLASER 5 -0.5"))
    assert "line 6: ROBOTLASER1 field 4 (angular_resolution) must be positive, got 0" in _refusal(
        tmp_path, LOG.replace(" 0.7853982 ", " 0 "))


def test_a_second_beam_geometry_is_refused(tmp_path: Path) -> None:
    message = _refusal(tmp_path, LOG.replace(" 0.7853982 ", " 0.7 "))
    assert "line 6: ROBOTLASER1 has 5 beams from -90° by 40.11°, line 4 had 5 beams from -90° by 45°" in message


def test_a_log_without_laser_lines_is_refused(tmp_path: Path) -> None:
    text = "# comment\nPARAM a 1 h 0\nODOM 0 0 0 0 0 0 1 h 1\n"
    assert "no FLASER or ROBOTLASER1 line in its 3 lines" in _refusal(tmp_path, text)
    with pytest.raises(AlconError, match="log file not found"):
        read_carmen_log(tmp_path / "missing.log")
