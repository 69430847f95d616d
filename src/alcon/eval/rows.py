"""The episode row: one (episode, planner) result, as ``episodes.sqlite`` stores it (SPEC §13).

:class:`EpisodeRow` is the one definition of the row. :func:`alcon.eval.runner.run_episode` builds
it, :mod:`alcon.eval.store` derives its table from the fields (:func:`sql_columns`), and the
summary, report and figures read it. Positions are metres in the map frame, yaws radians; flags are
0/1 integers, as in the table. ``dataclasses.asdict(row)`` gives the plain dict for JSON.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, get_args, get_type_hints

NOT_NULL: dict[str, bool] = {"not_null": True}
"""Field metadata of the columns that identify a row: ``NOT NULL`` in SQL."""
SQL_TYPES: dict[type, str] = {int: "INTEGER", float: "REAL", str: "TEXT"}


@dataclass(frozen=True)
class EpisodeRow:
    """One planner's result on one episode; the fields are the ``episodes`` columns, in order."""

    episode: int = field(metadata=NOT_NULL)
    """Episode index within the benchmark."""
    planner: str = field(metadata=NOT_NULL)
    """Planner name."""
    workspace: str = field(metadata=NOT_NULL)
    """Map YAML path or ``procedural:<seed>``."""
    seed: int = field(metadata=NOT_NULL)
    """Benchmark seed."""
    start_x: float
    """Start x (m)."""
    start_y: float
    """Start y (m)."""
    start_yaw: float
    """Start heading (rad)."""
    target_id: int
    """Object id of the first candidate's target in the workspace."""
    target_label: str
    """Its label."""
    target_x: float
    """Target centre x (m)."""
    target_y: float
    """Target centre y (m)."""
    target_size_x: float
    """Target box size along x (m)."""
    target_size_y: float
    """Target box size along y (m)."""
    furnish_seed: int | None
    """Seed that rebuilds the furnished map; None for procedural workspaces or no furnishing."""
    pvp_x: float
    """True PVP x of the first candidate (m)."""
    pvp_y: float
    """True PVP y (m)."""
    k_m: float
    """The first candidate's prior uncertainty K."""
    pred_x: float
    """Predicted PVP x (m)."""
    pred_y: float
    """Predicted PVP y (m)."""
    prior_failed: int
    """1 when any candidate's prior failed catastrophically, else 0."""
    n_targets: int
    """Number of candidates."""
    shortest_m: float
    """l: geodesic distance from the start to the nearest success region."""
    path_m: float
    """p: executed path length."""
    success: int
    """1 on success, else 0."""
    spl: float
    """S·l / max(p, l)."""
    soft_spl: float
    """max(0, 1 − d_T/d_0)·l / max(p, l)."""
    dtg_m: float
    """Geodesic distance to the goal at the end (0 on success)."""
    decisions: int
    """Subgoal decisions taken."""
    decision_ms_median: float
    """Median wall-clock time of a decision (ms); the one field that is not a function of the seed."""
    prior_model: str = "rigid"
    """The drift model of the prior: ``rigid`` or ``mapped`` (SPEC §4.1)."""
    travel_m: float | None = None
    """L: the mapped prior's earlier route from the PVP to the start (m); None for ``rigid``."""
    pvp_error_m: float = 0.0
    """|predicted − true PVP| of the first candidate (m)."""
    doors_closed: int = 0
    """Doors closed since the prior, a seal's included (SPEC §4.2; 0 in the prior's world)."""
    objects_moved: int = 0
    """Objects moved or removed since the prior (SPEC §4.2)."""
    candidates_blocked: int = 0
    """Candidates sealed off (SPEC §4.2)."""


def _sql_type(hint: Any) -> str:
    """``int`` → INTEGER, ``float`` → REAL, ``str`` → TEXT; ``X | None`` as X."""
    if get_args(hint):
        (hint,) = [a for a in get_args(hint) if a is not type(None)]
    return SQL_TYPES[hint]


def sql_columns() -> tuple[tuple[str, str], ...]:
    """``(name, SQL type)`` of every :class:`EpisodeRow` field, in field order."""
    hints = get_type_hints(EpisodeRow)
    return tuple(
        (f.name, _sql_type(hints[f.name]) + (" NOT NULL" if f.metadata.get("not_null") else "")) for f in fields(EpisodeRow)
    )
