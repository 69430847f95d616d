"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
"""The project's shared folder (``/work/shared`` as seen from ``/work/main/tests``)."""


@pytest.fixture(scope="session")
def shared_workspaces() -> Path:
    """``shared/data/workspaces`` (the real floor plans); skips the test when it is missing."""
    path = SHARED / "data" / "workspaces"
    if not path.is_dir():
        pytest.skip(f"shared data not found at {path}")
    return path
