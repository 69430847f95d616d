"""``episodes.sqlite`` through :class:`~alcon.eval.store.EpisodeStore` (SPEC §13)."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from alcon.eval.rows import EpisodeRow
from alcon.eval.store import COLUMNS, NAMES, EpisodeStore


def test_the_columns_are_the_row_fields_with_their_sql_types() -> None:
    assert NAMES == tuple(f.name for f in fields(EpisodeRow))
    types = dict(COLUMNS)
    assert [n for n, t in COLUMNS if t.endswith("NOT NULL")] == ["episode", "planner", "workspace", "seed"]
    assert (types["episode"], types["planner"]) == ("INTEGER NOT NULL", "TEXT NOT NULL")
    assert (types["k_m"], types["target_label"]) == ("REAL", "TEXT")
    assert (types["furnish_seed"], types["success"], types["decisions"], types["spl"]) == ("INTEGER",) * 3 + ("REAL",)


def test_rows_round_trip_unchanged(tmp_path: Path, make_row: Callable[..., EpisodeRow]) -> None:
    rows = [
        make_row(episode=1, planner="nf", k_m=1 / 3, start_yaw=-3.141592653589793, target_label="café table", furnish_seed=7),
        make_row(episode=0, planner="rf", success=0, spl=0.0, soft_spl=0.125, dtg_m=2.5, furnish_seed=None, prior_failed=1),
        make_row(episode=0, planner="alcon:linear", workspace="/maps/a b.yaml", n_targets=3, dtg_m=float("inf")),
    ]
    store = EpisodeStore(tmp_path / "episodes.sqlite")
    store.add(rows)
    store.close()
    store = EpisodeStore(tmp_path / "episodes.sqlite")  # a fresh connection reads what was committed
    try:
        back = store.rows()
        assert store.done() == {(1, "nf"), (0, "rf"), (0, "alcon:linear")}
    finally:
        store.close()
    # Ordered by episode, then planner; every value of the same type as written.
    expected = [rows[2], rows[1], rows[0]]
    assert back == expected
    assert all(type(getattr(r, f.name)) is type(getattr(o, f.name)) for r, o in zip(back, expected, strict=True) for f in fields(r))


def test_a_row_already_stored_is_kept(tmp_path: Path, make_row: Callable[..., EpisodeRow]) -> None:
    store = EpisodeStore(tmp_path / "episodes.sqlite")
    try:
        store.add([make_row(spl=0.25)])
        store.add([make_row(spl=0.75), make_row(planner="nf")])
        assert [(r.planner, r.spl) for r in store.rows()] == [("nf", 0.8), ("rf", 0.25)]
    finally:
        store.close()


def test_the_table_is_what_sqlite_readers_see(tmp_path: Path, make_row: Callable[..., EpisodeRow]) -> None:
    store = EpisodeStore(tmp_path / "episodes.sqlite")
    store.add([make_row()])
    store.close()
    with sqlite3.connect(tmp_path / "episodes.sqlite") as db:
        db.row_factory = sqlite3.Row
        (row,) = db.execute("SELECT * FROM episodes").fetchall()
    assert dict(row) == {
        "episode": 0, "planner": "rf", "workspace": "procedural:0", "seed": 0, "start_x": 1.25, "start_y": 2.5, "start_yaw": -1.0,
        "target_id": 3, "target_label": "toilet", "target_x": 4.0, "target_y": 5.0, "target_size_x": 0.4, "target_size_y": 0.6,
        "furnish_seed": None, "pvp_x": 3.5, "pvp_y": 4.5, "k_m": 1.0, "pred_x": 3.0, "pred_y": 4.0, "prior_failed": 0, "n_targets": 1,
        "shortest_m": 8.0, "path_m": 10.0, "success": 1, "spl": 0.8, "soft_spl": 0.8, "dtg_m": 0.0, "decisions": 7,
        "decision_ms_median": 1.5, "prior_model": "rigid", "travel_m": None, "pvp_error_m": 0.0,
        "doors_closed": 0, "objects_moved": 0, "candidates_blocked": 0,
    }
