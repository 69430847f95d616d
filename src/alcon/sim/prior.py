"""The drifted prior map handed to the planner (SPEC §4.6, §4.12).

:class:`Prior` is what the planner is told: an obstacle grid in the internal map's frame, the
predicted PVP(s) and K. How its grid is made is the drift model's business:

* ``rigid`` (:class:`Drift`, the paper table's protocol): the ground truth moved as one block, a
  true world point ``x`` appearing at ``T(x) = R(theta) (x - pvp) + pvp + e``, so the true PVP
  appears at the predicted PVP ``pvp + e``;
* ``mapped`` (:mod:`alcon.sim.mapped_prior`): the map a SLAM front-end builds along a drifting route.

:func:`write_prior_map` (``alcon maps prior``) writes an episode's drifted obstacle map, in the
true map's frame, as ROS YAML + PGM for RViz or Nav2 next to the true map.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import InitVar, dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
from scipy import ndimage

from alcon.errors import AlconError
from alcon.world.grid import UNKNOWN, Grid
from alcon.world.map_io import grid_to_rosmap, write_ros_map
from alcon.world.map_tools import MAP_SUFFIXES

if TYPE_CHECKING:  # episodes.py builds its specs on this module's Prior
    from alcon.sim.episodes import EpisodeSpec
    from alcon.sim.scene import Scene


@dataclass(frozen=True)
class Drift:
    """The rigid drift of one prior map."""

    pvp_xy: tuple[float, float]
    """True PVP (m); the rotation pivot."""
    offset_xy: tuple[float, float]
    """Translation e (m): predicted PVP minus true PVP."""
    rotation_rad: float
    """Rotation about the PVP."""

    def apply(self, world_xy: np.ndarray) -> np.ndarray:
        """Where true points ``(..., 2)`` appear in the prior map."""
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        d = np.asarray(world_xy, dtype=float) - self.pvp_xy
        rotated = np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)
        moved: np.ndarray = rotated + np.asarray(self.pvp_xy) + np.asarray(self.offset_xy)
        return moved

    def moved_grid(self, truth: Grid) -> Grid:
        """``truth`` moved by the drift, resampled into its own frame (nearest cell)."""
        pvp = truth.world_to_float_cell(self.pvp_xy)
        pred = truth.world_to_float_cell(np.asarray(self.pvp_xy) + self.offset_xy)
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        # Inverse rotation in (row, col) = (y, x) order, mapping prior cells back to true cells.
        inverse = np.array([[c, -s], [s, c]])
        offset = pvp - inverse @ pred
        cells = ndimage.affine_transform(truth.cells, inverse, offset=offset, order=0, mode="constant", cval=UNKNOWN)
        return Grid(cells.astype(np.uint8), truth.frame)


KErrorModel = Literal["uniform", "gaussian"]
"""How a prediction's error is spread within its K (:attr:`Prior.k_error`)."""


def k_error_model(value: object, name: str) -> KErrorModel:
    """``value`` as a :data:`KErrorModel`; :class:`AlconError` naming ``name`` otherwise."""
    if value not in get_args(KErrorModel):
        raise AlconError(f"{name} must be one of {', '.join(get_args(KErrorModel))}, got {value!r}")
    return value  # type: ignore[return-value]


def prior_anchored(value: object, name: str) -> bool:
    """``value`` as :attr:`Prior.anchored` (a bool, not 0/1 or a string); :class:`AlconError` naming
    ``name`` otherwise."""
    if not isinstance(value, bool):
        raise AlconError(f"{name} must be true or false, got {value!r}")
    return value


_MAKERS: weakref.WeakKeyDictionary[Prior, Callable[[], Grid]] = weakref.WeakKeyDictionary()
"""How each :class:`Prior` not read yet makes its grid, kept here and not on the prior: a drift
model's maker holds the truth (the true map it moves, the true route), and a planner is handed the
prior. Dropped when the grid is made, or with the prior."""


@dataclass(frozen=True, eq=False)
class Prior:
    """What the planner knows from the prior map (SPEC §7): no ground truth, only the map, the
    predictions and K.

    Sealed: nothing reachable from a prior's attributes refers to the truth. A drift model's grid
    costs time and only the prior-based planners read it, so it may be given as a zero-argument
    maker, which the prior does not hold (:data:`_MAKERS`) and calls on the first read of
    :attr:`grid`.
    """

    source: InitVar[Grid | Callable[[], Grid]]
    """The obstacle grid in the internal map's frame, or how to make it when first read."""
    predictions_xy: tuple[tuple[float, float], ...]
    """Predicted PVP of each candidate (m)."""
    k_m: tuple[float, ...]
    """Uncertainty radius K of each candidate (m)."""
    k_error: KErrorModel = "uniform"
    """What K means: ``uniform``, the error is uniform in the disk of radius K (the rigid model,
    the paper's protocol, SPEC §4.6); ``gaussian``, K is the 95% radius of a covariance's largest
    axis, ``K = sqrt(5.991 lambda_max)``, as a SLAM front-end reports it (the mapped model, SPEC §4.1)."""
    anchored: bool = False
    """Whether the prior is exact where the robot starts, its error growing along the route that
    made it (the mapped model, SPEC §4.1: a SLAM front-end's map, anchored at the robot's pose), so
    that the robot can track itself on it from the start; False: the whole map is drifted alike
    (the rigid model, SPEC §4.6)."""

    def __post_init__(self, source: Grid | Callable[[], Grid]) -> None:
        if isinstance(source, Grid):
            self.__dict__["grid"] = source  # the cached_property's slot: read as if made
        else:
            _MAKERS[self] = source

    @cached_property
    def grid(self) -> Grid:
        """The prior's obstacle grid, in the internal map's frame."""
        return _MAKERS.pop(self)()


@dataclass(frozen=True)
class PriorExport:
    """What :func:`write_prior_map` wrote."""

    yaml_path: Path
    """The prior map's YAML (its PGM lies beside it)."""
    spec: EpisodeSpec
    """The episode whose prior it is."""

    def describe(self) -> str:
        lines = [f"prior map of {self.spec.workspace}, episode {self.spec.episode} (seed {self.spec.seed}): {self.yaml_path}"]
        for i, t in enumerate(self.spec.targets):
            failed = ", catastrophic prior failure" if t.prior_failed else ""
            lines.append(
                f"  candidate {i}: {t.label} (object {t.object_id}); true PVP ({t.pvp_xy[0]:.2f}, {t.pvp_xy[1]:.2f}) m, "
                f"predicted ({t.pred_xy[0]:.2f}, {t.pred_xy[1]:.2f}) m, K {t.k_m:.2f} m, "
                f"rotation {math.degrees(t.rotation_rad):.2f} deg{failed}"
            )
        return "\n".join(lines)


def check_prior_path(out: str | Path) -> Path:
    """``out`` as a prior map's YAML path; :class:`AlconError` unless it is a ``.yaml`` in an existing folder."""
    out = Path(out)
    if out.suffix.lower() not in MAP_SUFFIXES:
        raise AlconError("the prior map is written as ROS YAML + PGM: name the output .yaml", source=out)
    if not out.parent.is_dir():
        raise AlconError("folder does not exist", source=out.parent)
    return out


def write_prior_map(spec: EpisodeSpec, scene: Scene, out: str | Path) -> PriorExport:
    """Write ``spec``'s drifted prior obstacle map (:meth:`EpisodeSpec.prior` on ``scene``, the
    scene it was sampled on) to ``out`` as ROS YAML + PGM, trinary, in the true map's frame."""
    out = check_prior_path(out)
    write_ros_map(grid_to_rosmap(spec.prior(scene).grid), out, mode="trinary")
    return PriorExport(out, spec)
