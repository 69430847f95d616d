"""The ``ros`` fixture: a real ``roscore`` on a free loopback port for a module's tests (see ros_harness)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator

import pytest
from ros_harness import Ros


@pytest.fixture(scope="module")
def ros(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Ros]:
    """A running ``roscore`` for the module's tests; every process is stopped afterwards."""
    if shutil.which("roscore") is None:
        pytest.skip("roscore is not on PATH: apt-get install ros-core (README)")
    r = Ros(tmp_path_factory.mktemp("ros"))
    try:
        r.start_core()
        yield r
    finally:
        r.stop_all()
