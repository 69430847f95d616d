"""The one error type: a refusal is one line, whatever the names in it hold."""

from __future__ import annotations

import math

import pytest

from alcon.errors import AlconError, finite


def test_a_refusal_names_its_source_first() -> None:
    assert str(AlconError("room image not found", source="maps/a.png")) == "maps/a.png: room image not found"
    assert str(AlconError("--planners is empty")) == "--planners is empty"


def test_a_line_break_in_a_file_name_stays_on_one_line() -> None:
    # A sidecar may name a room image "a\nb.png"; the fuzzer found the refusal then spanned two lines.
    err = AlconError("room image not found", source="/tmp/x/a\nb.png")
    assert str(err) == "/tmp/x/a\\nb.png: room image not found" and "\n" not in str(err)
    assert str(AlconError("bad value 'x\r\ny'")) == "bad value 'x\\r\\ny'"
    assert err.source == "/tmp/x/a\nb.png"  # the record keeps the name as it was


def test_finite_accepts_numbers_and_refuses_the_rest_with_the_name() -> None:
    assert finite("2.5", "K") == 2.5 and finite(3, "K") == 3.0
    with pytest.raises(AlconError, match="^K must be a number, got 'x'$"):
        finite("x", "K")
    with pytest.raises(AlconError, match="^pose x must be finite, got nan$"):
        finite(math.nan, "pose x")
