"""Maps of any cell size on the planning grid: conservative resampling (SPEC §2, §14)."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid, GridFrame
from alcon.world.resample import (
    covering_cells,
    lattice_frame,
    planning_frame,
    resample_cells,
    resample_grid,
    sample_nearest,
    source_ranges,
    sub_frame,
)

F, X, U = FREE, OCCUPIED, UNKNOWN  # free, occupied (X), unknown


def upsample(grid: Grid, factor: int) -> Grid:
    """Each cell as ``factor`` x ``factor`` cells of the same value (how the fine test maps are made)."""
    cells = np.repeat(np.repeat(grid.cells, factor, axis=0), factor, axis=1)
    return Grid.from_cells(cells, grid.resolution_m / factor, grid.frame.origin_xy)


def test_each_planning_cell_follows_the_conservative_rule() -> None:
    # 0.05 m cells, 2 x 2 of them per 0.1 m cell: (occupied + free), (free + unknown),
    # (unknown only), (free only).
    fine = np.array([
        [X, F, F, U],
        [F, F, U, U],
        [U, U, F, F],
        [U, U, F, F],
    ], dtype=np.uint8)
    out = resample_grid(Grid.from_cells(fine, 0.05), 0.1)
    assert out.resolution_m == 0.1 and out.frame.origin_xy == (0.0, 0.0)
    assert out.cells.tolist() == [[X, F], [U, F]]


def test_one_occupied_cell_wins_over_any_number_of_free_ones() -> None:
    fine = np.full((4, 4), F, np.uint8)
    fine[3, 3] = X
    assert resample_grid(Grid.from_cells(fine, 0.025), 0.1).cells.tolist() == [[X]]
    fine[3, 3] = U
    assert resample_grid(Grid.from_cells(fine, 0.025), 0.1).cells.tolist() == [[F]]


def test_a_map_already_on_the_planning_grid_is_returned_unchanged() -> None:
    grid = Grid.from_cells(np.array([[F, X, U]], np.uint8), 0.1, (2.0, -1.0))
    assert resample_grid(grid, 0.1) is grid
    copy = resample_cells(grid.cells, grid.frame, grid.frame)
    assert copy.tolist() == [[F, X, U]] and copy is not grid.cells


def test_cells_sharing_only_an_edge_do_not_count() -> None:
    # Planning cell 0 spans x in [0, 0.1): 0.05 m cells 0 and 1, not cell 2 (which starts at 0.1).
    fine = np.array([[F, F, X, X]], dtype=np.uint8)
    frame = GridFrame((1, 4), 0.05)
    rows, cols = source_ranges(GridFrame((1, 2), 0.1), frame, 0), source_ranges(GridFrame((1, 2), 0.1), frame, 1)
    assert cols[0].tolist() == [0, 2] and cols[1].tolist() == [2, 4]
    assert rows[0].tolist() == [0] and rows[1].tolist() == [1]
    assert resample_cells(fine, frame, GridFrame((1, 2), 0.1)).tolist() == [[F, X]]


def test_a_non_integer_ratio_counts_every_overlapping_cell() -> None:
    # 0.03 m cells: [0, .03), [.03, .06), [.06, .09), [.09, .12), [.12, .15), ...; planning cell 0
    # ([0, .1)) overlaps cells 0-3, cell 1 ([.1, .2)) overlaps cells 3-6, cell 2 ([.2, .3)) cells 6-9.
    src = GridFrame((1, 10), 0.03)
    dst = GridFrame((1, 3), 0.1)
    lo, hi = source_ranges(dst, src, 1)
    assert lo.tolist() == [0, 3, 6] and hi.tolist() == [4, 7, 10]
    cells = np.array([[F, F, F, X, F, F, U, U, U, U]], dtype=np.uint8)
    # Cell 3 is occupied: both cells 0 and 1 overlap it. Cell 2 holds cell 6 (unknown) .. 9: unknown.
    assert resample_cells(cells, src, dst).tolist() == [[X, X, U]]
    cells[0, 3] = U
    assert resample_cells(cells, src, dst).tolist() == [[F, F, U]]


def test_a_coarse_map_is_upsampled_cell_by_cell() -> None:
    coarse = Grid.from_cells(np.array([[F, X], [U, F]], np.uint8), 0.2)
    out = resample_grid(coarse, 0.1)
    assert out.shape == (4, 4)
    assert out.cells.tolist() == [[F, F, X, X], [F, F, X, X], [U, U, F, F], [U, U, F, F]]


def test_a_partial_last_cell_reads_only_the_map() -> None:
    # Five 0.05 m cells (0.25 m): the third planning cell holds one map cell and 0.05 m beyond the map.
    frame = planning_frame(GridFrame((1, 5), 0.05), 0.1)
    assert frame.shape == (1, 3) and frame.origin_xy == (0.0, 0.0)
    assert resample_cells(np.array([[U, U, U, U, F]], np.uint8), GridFrame((1, 5), 0.05), frame).tolist() == [[U, U, F]]
    # Two planning cells left of the map read nothing; then (F, X) -> X, (U, U) -> U, (F) -> F.
    outside = GridFrame((1, 5), 0.1, (-0.2, 0.0))
    assert resample_cells(np.array([[F, X, U, U, F]], np.uint8), GridFrame((1, 5), 0.05), outside).tolist() == [[U, U, X, U, F]]


def test_upsampling_and_resampling_back_is_the_identity() -> None:
    rng = np.random.default_rng(4)
    coarse = Grid.from_cells(rng.integers(0, 3, (23, 31)).astype(np.uint8), 0.1, (-3.2, 1.7))
    for factor in (2, 4, 5):
        back = resample_grid(upsample(coarse, factor), 0.1)
        assert back.shape == coarse.shape
        assert back.frame.origin_xy == pytest.approx(coarse.frame.origin_xy)
        assert (back.cells == coarse.cells).all()


def test_lattice_frame_covers_the_box_on_the_anchors_lattice() -> None:
    frame = lattice_frame((-0.05, 0.0), (0.26, 0.1), 0.1, anchor_xy=(0.03, 0.0))
    # Edges at 0.03 + k * 0.1: -0.07 .. 0.33 covers -0.05 .. 0.26 (4 columns); rows 0 .. 0.1 (1 row).
    assert frame.shape == (1, 4)
    assert frame.origin_xy == pytest.approx((-0.07, 0.0))
    assert frame.resolution_m == 0.1


def test_room_ids_take_the_cell_under_each_planning_centre() -> None:
    ids = np.array([[1, 1, 2, 2, 3], [1, 1, 2, 2, 3]], dtype=np.int32)
    src = GridFrame((2, 5), 0.05)
    dst = GridFrame((1, 3), 0.1)
    # Centres at x = 0.05, 0.15, 0.25 fall in 0.05 m cells 1, 3 and 5 (outside: 0); y = 0.05: row 1.
    assert sample_nearest(ids, src, dst).tolist() == [[1, 2, 0]]


def test_resampling_a_block_matches_resampling_the_whole() -> None:
    # How WaypointPlanner updates only the changed part of a growing map, here on a 0.03 m map.
    rng = np.random.default_rng(7)
    src = GridFrame((47, 53), 0.03, (0.4, -0.2))
    cells = rng.integers(0, 3, src.shape).astype(np.uint8)
    dst = lattice_frame((0.4, -0.2), (0.4 + 53 * 0.03, -0.2 + 47 * 0.03), 0.1, (0.4, -0.2))
    whole = resample_cells(cells, src, dst)
    changed_rows, changed_cols = (11, 19), (30, 41)
    d_rows, d_cols = covering_cells(src, dst, changed_rows, changed_cols)
    assert d_rows == (3, 6) and d_cols == (9, 13)  # rows 0.33..0.57 m, columns 0.9..1.23 m
    s_rows, s_cols = covering_cells(dst, src, d_rows, d_cols)
    part = cells[s_rows[0] : s_rows[1], s_cols[0] : s_cols[1]]
    block = resample_cells(part, sub_frame(src, s_rows, s_cols), sub_frame(dst, d_rows, d_cols))
    assert (block == whole[d_rows[0] : d_rows[1], d_cols[0] : d_cols[1]]).all()
