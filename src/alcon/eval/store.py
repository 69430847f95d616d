"""``episodes.sqlite``: one row per (episode, planner), committed as each finishes (SPEC §13).

Rows are written by a single writer in the main process, whatever the backend; a unique key on
(episode, planner) makes a resumed run add each missing row exactly once.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable
from pathlib import Path

COLUMNS: tuple[tuple[str, str], ...] = (
    ("episode", "INTEGER NOT NULL"),
    ("planner", "TEXT NOT NULL"),
    ("workspace", "TEXT NOT NULL"),
    ("seed", "INTEGER NOT NULL"),
    ("start_x", "REAL"),
    ("start_y", "REAL"),
    ("start_yaw", "REAL"),
    ("target_id", "INTEGER"),
    ("target_label", "TEXT"),
    ("target_x", "REAL"),
    ("target_y", "REAL"),
    ("pvp_x", "REAL"),
    ("pvp_y", "REAL"),
    ("k_m", "REAL"),
    ("pred_x", "REAL"),
    ("pred_y", "REAL"),
    ("prior_failed", "INTEGER"),
    ("n_targets", "INTEGER"),
    ("shortest_m", "REAL"),
    ("path_m", "REAL"),
    ("success", "INTEGER"),
    ("spl", "REAL"),
    ("soft_spl", "REAL"),
    ("dtg_m", "REAL"),
    ("decisions", "INTEGER"),
    ("decision_ms_median", "REAL"),
)
NAMES = tuple(name for name, _ in COLUMNS)


class EpisodeStore:
    """An append-only table of episode results."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._db = sqlite3.connect(self.path)
        self._db.execute("PRAGMA journal_mode=WAL")
        cols = ", ".join(f"{n} {t}" for n, t in COLUMNS)
        self._db.execute(f"CREATE TABLE IF NOT EXISTS episodes ({cols}, PRIMARY KEY (episode, planner))")
        self._db.execute("CREATE TABLE IF NOT EXISTS run (key TEXT PRIMARY KEY, value TEXT)")
        self._db.commit()

    def add(self, rows: Iterable[dict[str, object]]) -> None:
        """Insert rows and commit at once (a row already present is kept as it is)."""
        marks = ", ".join("?" for _ in NAMES)
        self._db.executemany(
            f"INSERT OR IGNORE INTO episodes ({', '.join(NAMES)}) VALUES ({marks})",
            [tuple(r[n] for n in NAMES) for r in rows],
        )
        self._db.commit()

    def done(self) -> set[tuple[int, str]]:
        return {(int(e), str(p)) for e, p in self._db.execute("SELECT episode, planner FROM episodes")}

    def rows(self) -> list[dict[str, object]]:
        cur = self._db.execute(f"SELECT {', '.join(NAMES)} FROM episodes ORDER BY episode, planner")
        return [dict(zip(NAMES, r)) for r in cur]

    def get_meta(self, key: str) -> str | None:
        row = self._db.execute("SELECT value FROM run WHERE key = ?", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        self._db.execute("INSERT OR REPLACE INTO run (key, value) VALUES (?, ?)", (key, value))
        self._db.commit()

    def close(self) -> None:
        self._db.close()
