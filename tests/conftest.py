"""Shared test fixtures."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from alcon.sim.sensor import FovSensor
from alcon.world.geodesic import GridGraph
from alcon.world.grid import FREE
from alcon.world.traversability import main_component, traversable_mask
from alcon.world.workspace import Workspace

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
"""The project's shared folder (``/work/shared`` as seen from ``/work/main/tests``)."""


@pytest.fixture(scope="session")
def shared_workspaces() -> Path:
    """``shared/data/workspaces`` (the real floor plans); skips the test when it is missing."""
    path = SHARED / "data" / "workspaces"
    if not path.is_dir():
        pytest.skip(f"shared data not found at {path}")
    return path


def shortest_from_map(ws: Workspace, row: dict[str, object]) -> float | None:
    """l from the row's start and target and the workspace alone; None when the target is not in it."""
    tid = int(row["target_id"])  # type: ignore[arg-type]
    if tid >= len(ws.objects):
        return None
    obj = ws.objects[tid]
    if obj.label != row["target_label"] or obj.center_xy != (row["target_x"], row["target_y"]):
        return None
    grid = ws.grid
    trav = main_component(traversable_mask(grid))
    cand = np.argwhere(trav)
    cand = cand[obj.distance_m(grid.cell_to_world(cand)) <= 1.6]
    box = ws.object_cells(obj)
    sensor = FovSensor(grid.cells != FREE, grid.resolution_m)
    seen = sensor.line_of_sight(np.repeat(cand, len(box), axis=0), np.tile(box, (len(cand), 1)))
    region = cand[seen.reshape(len(cand), len(box)).any(axis=1)]
    field = GridGraph.build(trav, grid.resolution_m).field(region)
    start = grid.world_to_cell(np.array([row["start_x"], row["start_y"]], dtype=float))
    return float(field.distance_m[start[0], start[1]])


@pytest.fixture(scope="session")
def ell_from_map() -> Callable[[Workspace, dict[str, object]], float | None]:
    """SPEC §13: anyone must be able to recompute l from a row and the map alone; this does it
    independently of the package's own success-region code."""
    return shortest_from_map
