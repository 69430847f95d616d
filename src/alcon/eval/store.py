"""``episodes.sqlite``: one row per (episode, planner), committed as each finishes (SPEC §13).

Rows are written by a single writer in the main process, whatever the backend; a unique key on
(episode, planner) makes a resumed run add each missing row exactly once.

Crash safety: the database runs in WAL mode and each :meth:`EpisodeStore.add` is one transaction,
committed before the next job is taken, so a process killed at any point (SIGKILL included) leaves
every finished job's rows and none of the job in flight; SQLite rolls the WAL forward on the next
open. A file that is not an episodes database, or lacks a column, is refused with an
:class:`~alcon.errors.AlconError` before anything is written to it.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable
from pathlib import Path

from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow, sql_columns

COLUMNS: tuple[tuple[str, str], ...] = sql_columns()
"""``(name, SQL type)`` of the ``episodes`` table: the fields of :class:`EpisodeRow`."""
NAMES = tuple(name for name, _ in COLUMNS)


class EpisodeStore:
    """An append-only table of episode results."""

    def __init__(self, path: Path):
        self.path = Path(path)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as err:
            raise AlconError(f"cannot open the episodes database ({err})", self.path) from None
        try:
            # Read first: a file that is not SQLite fails here, before anything is written to it.
            self._db.execute("SELECT count(*) FROM sqlite_master").fetchone()
            self._check_columns()
            self._db.execute("PRAGMA journal_mode=WAL")
            cols = ", ".join(f"{n} {t}" for n, t in COLUMNS)
            self._db.execute(f"CREATE TABLE IF NOT EXISTS episodes ({cols}, PRIMARY KEY (episode, planner))")
            self._db.execute("CREATE TABLE IF NOT EXISTS run (key TEXT PRIMARY KEY, value TEXT)")
            self._db.commit()
        except sqlite3.DatabaseError as err:
            self._db.close()
            raise AlconError(f"not an alcon episodes database ({err})", self.path) from None
        except AlconError:
            self._db.close()
            raise

    def _check_columns(self) -> None:
        have = {str(row[1]) for row in self._db.execute("PRAGMA table_info(episodes)")}
        if not have:
            return
        missing = [n for n in NAMES if n not in have]
        if missing:
            raise AlconError(
                f"not an alcon episodes database (table 'episodes' has no column named {missing[0]!r}; "
                f"missing column(s): {', '.join(missing)})",
                self.path,
            )

    def add(self, rows: Iterable[EpisodeRow]) -> None:
        """Insert rows and commit at once (a row already present is kept as it is)."""
        marks = ", ".join("?" for _ in NAMES)
        self._db.executemany(
            f"INSERT OR IGNORE INTO episodes ({', '.join(NAMES)}) VALUES ({marks})",
            [tuple(getattr(r, n) for n in NAMES) for r in rows],
        )
        self._db.commit()

    def done(self) -> set[tuple[int, str]]:
        """The (episode, planner) pairs stored."""
        return {(int(e), str(p)) for e, p in self._db.execute("SELECT episode, planner FROM episodes")}

    def rows(self) -> list[EpisodeRow]:
        """Every row, by episode and planner."""
        cur = self._db.execute(f"SELECT {', '.join(NAMES)} FROM episodes ORDER BY episode, planner")
        return [EpisodeRow(**dict(zip(NAMES, r, strict=True))) for r in cur]

    def get_meta(self, key: str) -> str | None:
        row = self._db.execute("SELECT value FROM run WHERE key = ?", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        self._db.execute("INSERT OR REPLACE INTO run (key, value) VALUES (?, ?)", (key, value))
        self._db.commit()

    def close(self) -> None:
        self._db.close()
