"""Pictures of LD-ALC episodes: one frame per decision, as a GIF or a PNG (SPEC §13 ``alcon render``).

A frame shows, on the map frame (x right, y up):

- the ground truth, faint, where the robot has not looked yet;
- the internal map (known free white, known occupied near-black);
- the frontier cells of the decision (blue);
- the planner's score map as a heat overlay, when the planner has one (each cell widened to
  0.4 m so that TFP's one-cell cues show);
- each candidate's prior disk of radius K around its predicted PVP (orange ring, cross);
- the true target box and the true PVP (green);
- the path so far (red), the start (square), the robot and its heading (navy);
- the current subgoal (magenta diamond);
- for a planner that registers its prior (``Choice.registrations``, ``alcon+reg``): each
  candidate's prior window where the registration lays its walls over the internal map (green;
  faint where the registration was not used) and the re-centred, narrowed belief disk with its
  registered PVP (green ring, plus), and while it drives the prior's route, the prior's walls
  around the robot where its tracking lays them and, after it hands over to the belief search, the
  disks its tracking placed (purple), with a legend line of its own;
- a title: planner, decision index, path length and success.

With ``overlay_prior`` (``alcon render --overlay-prior``, SPEC §4.1) the map layers are instead
the true map's walls (dark) and the prior map's occupied cells (orange where only the prior has a
wall, brown where both agree), without frontiers, so the bend and the doubled walls of a drift
show; a mapped prior's earlier route is drawn twice, its true poses (grey) and its odometry
estimate (purple), which meet at the start, where the estimate is anchored.

In a changed world (SPEC §4.2, ``spec.change``) the truth is the world now, and what changed since
the prior is marked over every layer: the closed doors' cells (yellow) and a seal ring's cells
(pink); a moved object's old box dashed and its new box solid, a removed object's old box dashed
and crossed (teal); a further legend line names them.

Drawing is numpy plus Pillow (a core dependency): the map layers are rasterised at one pixel per
cell and scaled, the markers are drawn at sub-pixel positions with ``ImageDraw``. The same
:class:`EpisodeCanvas` draws the frames of ``alcon render`` and the ``rgb_array`` frames of the
Gymnasium env (:mod:`alcon.envs.ldalc`). GIF and PNG files are encoded by Pillow and written
atomically (temporary file, then rename).

:func:`render_episode` runs the episode through :func:`alcon.eval.runner.run_episode`, whose trace
callback sees each :class:`~alcon.planners.episode.Step` before the decision is executed and once
more at the end, so a GIF has one frame per decision plus the final frame. Each frame is a
:class:`FrameState` snapshot: the known window of the internal map is copied, not the full grid.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont
from scipy import ndimage

from alcon._io import atomic_write_bytes
from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow
from alcon.planners.episode import Step
from alcon.planners.registered import CandidateRegistration
from alcon.planning.decision import Decision, Subgoal
from alcon.sim.episodes import EpisodeSpec
from alcon.sim.prior import Prior
from alcon.sim.scene import Scene
from alcon.world.catalog import is_generated
from alcon.world.change import ChangeRecord
from alcon.world.grid import FREE, OCCUPIED

MAX_IMAGE_PX: int = 800
"""Default size of the map area's longer side, in pixels."""
MAX_CELL_PX: float = 8.0
"""A cell is never drawn larger than this many pixels."""
GIF_FRAME_MS: int = 400
"""Display time of one GIF frame."""
GIF_LAST_FRAME_MS: int = 2000
"""Display time of the final GIF frame."""
MARGIN_M: float = 1.0
"""Margin around the region of interest when a frame is cropped."""
FORMATS: tuple[str, ...] = (".gif", ".png")
SCORE_DILATION_M: float = 0.2
"""The score overlay shows each cell's score as a square of this half-width (m)."""

# RGB colours of the layers.
TRUTH_FREE = (232, 232, 236)
TRUTH_OCCUPIED = (190, 190, 198)
TRUTH_UNKNOWN = (214, 214, 220)
KNOWN_FREE = (255, 255, 255)
KNOWN_OCCUPIED = (35, 35, 40)
FRONTIER = (30, 120, 255)
PATH = (220, 30, 30)
ROBOT = (20, 30, 110)
SUBGOAL = (220, 0, 200)
PRIOR = (255, 140, 0)
TARGET = (0, 150, 60)
TEXT = (20, 20, 20)
BACKGROUND = (250, 250, 250)
# The prior overlay's layers.
TRUE_WALL = (70, 70, 80)
PRIOR_WALL = (255, 120, 0)
BOTH_WALL = (150, 75, 20)
ROUTE_TRUE = (150, 150, 160)
ROUTE_ESTIMATED = (130, 50, 200)
DOOR_CLOSED = (240, 200, 0)
SEAL = (255, 90, 160)
MOVED = (0, 170, 190)
REGISTERED = (0, 190, 120)
TRACKED = (150, 60, 200)

LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("path", PATH),
    ("robot", ROBOT),
    ("frontier", FRONTIER),
    ("subgoal", SUBGOAL),
    ("prior K / predicted PVP", PRIOR),
    ("target / true PVP", TARGET),
)

OVERLAY_LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("true walls", TRUE_WALL),
    ("prior walls", PRIOR_WALL),
    ("both", BOTH_WALL),
    ("earlier route, true", ROUTE_TRUE),
    ("earlier route, estimated", ROUTE_ESTIMATED),
)
"""The second legend line of a prior overlay."""

CHANGE_LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("closed door", DOOR_CLOSED),
    ("seal", SEAL),
    ("moved: old dashed, new solid", MOVED),
    ("removed: crossed", MOVED),
)
"""The legend line of a changed world (SPEC §4.2)."""

REGISTERED_LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("registered prior walls, disk and PVP (faint: not used)", REGISTERED),
    ("tracked prior around the robot, tracked disk and PVP", TRACKED),
)
"""The legend line of a planner that registers its prior (``alcon+reg``, issue 25)."""

DASH_PX: float = 5.0
"""Length of a dash (and of a gap) of a moved object's old box, in pixels."""

Crop = tuple[int, int, int, int]
"""(row0, row1, col0, col1) of the grid: rows row0..row1-1, columns col0..col1-1."""


@dataclass(frozen=True, eq=False)
class FrameState:
    """What one frame shows: a snapshot of the episode at a decision."""

    decision: int
    """Decision index (the number of decisions made before this frame)."""
    offset: tuple[int, int]
    """Grid cell of ``internal[0, 0]``."""
    internal: NDArray[np.uint8]
    """The internal map inside its known window (a copy)."""
    cell: tuple[int, int]
    """Robot cell."""
    yaw_rad: float
    """Robot heading."""
    trajectory: NDArray[np.int64]
    """``(n, 2)`` cells driven so far, from the start."""
    frontiers: NDArray[np.int64]
    """``(m, 2)`` frontier cells of the decision."""
    subgoal: tuple[int, int] | None
    """The subgoal chosen at this decision; None on the final frame."""
    path_m: float
    """Path length so far (m)."""
    success: bool
    """Whether the target has been recognised."""
    final: bool
    """Whether this is the last frame of the episode."""
    score: NDArray[np.uint8] | None = None
    """Score map inside the same window as ``internal``, or None."""
    registered: tuple[RegisteredView, ...] = ()
    """The registered prior of each candidate the planner registered (``Choice.registrations``)."""
    tracked: NDArray[np.int64] | None = None
    """``(n, 2)`` grid cells where the prior's walls around the robot land as tracked
    (``Choice.tracking``), or None."""

    @property
    def window(self) -> Crop:
        r0, c0 = self.offset
        return r0, r0 + self.internal.shape[0], c0, c0 + self.internal.shape[1]


@dataclass(frozen=True, eq=False)
class RegisteredView:
    """One candidate's registered prior in a frame (issue 25)."""

    cells: NDArray[np.int64]
    """``(n, 2)`` grid cells where the prior window's walls land under the registration."""
    centre_xy: tuple[float, float]
    """The belief disk's centre (m): the registered PVP where the registration is used."""
    radius_m: float
    """The belief disk's radius (m)."""
    used: bool
    """Whether the registration re-centred the disk (else it is drawn faint)."""
    tracked: bool = False
    """Whether the disk is the tracked prediction's (drawn in TRACKED where the registration is not used)."""


def registered_views(registrations: Sequence[CandidateRegistration]) -> tuple[RegisteredView, ...]:
    """What a frame shows of a choice's registrations: those that found a pose, and the disks the
    robot's tracking placed."""
    return tuple(RegisteredView(np.zeros((0, 2), np.int64) if c.registration is None
                                else np.asarray(c.registration.window_cells, dtype=np.int64).reshape(-1, 2),
                                c.centre_xy, c.radius_m, c.used, c.tracked)
                 for c in registrations if c.registration is not None or c.tracked)


def _frontier_cells(decision: Decision) -> NDArray[np.int64]:
    clusters = decision.frontiers
    if not clusters:
        return np.zeros((0, 2), np.int64)
    return np.concatenate([f.cells for f in clusters]).astype(np.int64)


def snapshot(
    sim: Any,
    decision: Decision | None,
    subgoal: Subgoal | tuple[int, int] | None,
    score: NDArray[np.uint8] | None = None,
    final: bool = False,
    registered: tuple[RegisteredView, ...] = (),
    tracked: NDArray[np.int64] | None = None,
) -> FrameState:
    """Copy what a frame needs from a :class:`~alcon.sim.simulation.Simulation` and its decision.

    ``score`` is a score map of the full grid's shape (or None); it is cropped like the internal
    map. ``registered`` is the registered prior of the decision's choice (:func:`registered_views`),
    ``tracked`` the window of its tracking registration.
    """
    rows, cols = sim.internal.known_window()
    if rows.stop <= rows.start or cols.stop <= cols.start:
        rows, cols = slice(sim.cell[0], sim.cell[0] + 1), slice(sim.cell[1], sim.cell[1] + 1)
    internal = sim.internal.grid.cells[rows, cols].copy()
    cropped = None if score is None else np.asarray(score, dtype=np.uint8)[rows, cols].copy()
    goal = subgoal.cell if isinstance(subgoal, Subgoal) else subgoal
    return FrameState(
        decision=int(sim.decisions),
        offset=(rows.start, cols.start),
        internal=internal,
        cell=(int(sim.cell[0]), int(sim.cell[1])),
        yaw_rad=float(sim.yaw_rad),
        trajectory=np.asarray(sim.trajectory, dtype=np.int64).reshape(-1, 2),
        frontiers=_frontier_cells(decision) if decision is not None else np.zeros((0, 2), np.int64),
        subgoal=None if goal is None else (int(goal[0]), int(goal[1])),
        path_m=float(sim.path_m),
        success=bool(sim.success),
        final=final,
        score=cropped,
        registered=registered,
        tracked=tracked,
    )


def _font(size: int) -> Any:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def heat_colour(values: NDArray[np.floating]) -> NDArray[np.float64]:
    """A black-body-like ramp for values in [0, 1]: dark red, red, orange, yellow."""
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)[..., None]
    lo = np.array([150.0, 0.0, 0.0])
    mid = np.array([255.0, 60.0, 0.0])
    hi = np.array([255.0, 230.0, 40.0])
    out: NDArray[np.float64] = np.where(v < 0.5, lo + (mid - lo) * (v / 0.5), mid + (hi - mid) * ((v - 0.5) / 0.5))
    return out


class EpisodeCanvas:
    """A fixed-size drawing surface for one episode: the true map, a crop of it, and a scale.

    ``crop`` defaults to the whole grid; it may reach past the grid (the outside is drawn as
    unknown), so that a predicted PVP off the map stays in view. ``max_px`` bounds the longer side
    of the map area; small maps are enlarged up to :data:`MAX_CELL_PX` pixels per cell, large ones
    shrunk. Markers are clipped to the map area. ``registered`` adds the legend line of a planner
    that registers its prior (the frames carry what it registered). ``overlay_prior`` draws the prior's walls over the
    true map's in place of the internal map, the score and the frontiers (module docstring), with
    a second legend line.
    """

    TITLE_PX = 40
    LEGEND_PX = 20

    def __init__(
        self,
        scene: Scene,
        spec: EpisodeSpec,
        prior: Prior,
        planner: str,
        crop: Crop | None = None,
        max_px: int = MAX_IMAGE_PX,
        overlay_prior: bool = False,
        registered: bool = False,
    ):
        self.scene, self.spec, self.prior, self.planner = scene, spec, prior, planner
        self.overlay_prior = overlay_prior
        self.legend: tuple[tuple[tuple[str, tuple[int, int, int]], ...], ...] = (
            (tuple(e for e in LEGEND if e[1] != FRONTIER), OVERLAY_LEGEND) if overlay_prior else (LEGEND,))
        if spec.change is not None:
            self.legend += (CHANGE_LEGEND,)
        if registered:
            self.legend += (REGISTERED_LEGEND,)
        grid = scene.grid
        h, w = grid.shape
        if crop is None:
            crop = (0, h, 0, w)
        r0, r1, c0, c1 = (int(v) for v in crop)
        self.crop: Crop = (r0, max(r1, r0 + 1), c0, max(c1, c0 + 1))
        r0, r1, c0, c1 = self.crop
        self.rows, self.cols = r1 - r0, c1 - c0
        self.scale = min(MAX_CELL_PX, max_px / max(self.rows, self.cols))
        self.map_w = max(1, int(round(self.cols * self.scale)))
        self.map_h = max(1, int(round(self.rows * self.scale)))
        self._font = _font(13)
        self._font_small = _font(11)
        measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
        legend_w = max(6 + sum(25 + int(measure.textlength(name, font=self._font_small)) for name, _ in line) for line in self.legend)
        self.width = max(self.map_w, legend_w, 360)
        self.height = self.map_h + self.TITLE_PX + self.LEGEND_PX * len(self.legend)
        self.x0 = (self.width - self.map_w) // 2
        """Left edge of the map area (the map is centred when the legend is wider)."""
        base = np.empty((self.rows, self.cols, 3), np.float64)
        base[:] = TRUTH_UNKNOWN
        ir0, ir1, ic0, ic1 = max(r0, 0), min(r1, h), max(c0, 0), min(c1, w)
        if ir1 > ir0 and ic1 > ic0:
            truth = grid.cells[ir0:ir1, ic0:ic1]
            view = base[ir0 - r0 : ir1 - r0, ic0 - c0 : ic1 - c0]
            view[truth == FREE] = TRUTH_FREE
            view[truth == OCCUPIED] = TRUTH_OCCUPIED
            if overlay_prior:
                prior_wall = prior.grid.cells[ir0:ir1, ic0:ic1] == OCCUPIED  # the prior is in the internal map's frame
                view[truth == OCCUPIED] = TRUE_WALL
                view[prior_wall & (truth != OCCUPIED)] = PRIOR_WALL
                view[prior_wall & (truth == OCCUPIED)] = BOTH_WALL
        self._truth_rgb = base
        # What changed (SPEC §4.2), in crop coordinates: drawn over every layer of every frame.
        self._changed: list[tuple[NDArray[np.int64], tuple[int, int, int]]] = []
        if spec.change is not None:
            for cells, colour in ((spec.change.closed_cells, DOOR_CLOSED), (spec.change.sealed_cells, SEAL)):
                c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
                c = c[(c[:, 0] >= r0) & (c[:, 0] < r1) & (c[:, 1] >= c0) & (c[:, 1] < c1)] - (r0, c0)
                self._changed.append((c, colour))

    # -- geometry (pixels of the map area, v from its top) ------------------------------------

    def cell_px(self, cells: Any) -> NDArray[np.float64]:
        """Pixel (u, v) of the centres of grid ``cells`` ``(..., 2)`` in the map area."""
        rc = np.asarray(cells, dtype=np.float64)
        _, r1, c0, _ = self.crop
        return np.stack([(rc[..., 1] - c0 + 0.5) * self.scale, (r1 - rc[..., 0] - 0.5) * self.scale], axis=-1)

    def world_px(self, xy: Any) -> NDArray[np.float64]:
        """Pixel (u, v) of world points ``(..., 2)`` (metres) in the map area."""
        return self.cell_px(self.scene.grid.world_to_float_cell(xy))

    def metres_px(self, metres: float) -> float:
        return metres / self.scene.grid.resolution_m * self.scale

    # -- layers -------------------------------------------------------------------------------

    def _raster(self, state: FrameState) -> NDArray[np.uint8]:
        """Map layers at one pixel per crop cell, row 0 = min y (flipped later)."""
        rgb = self._truth_rgb.copy()
        r0, r1, c0, c1 = self.crop
        wr0, wr1, wc0, wc1 = state.window
        ir0, ir1, ic0, ic1 = max(r0, wr0), min(r1, wr1), max(c0, wc0), min(c1, wc1)
        if ir1 > ir0 and ic1 > ic0 and not self.overlay_prior:
            known = state.internal[ir0 - wr0 : ir1 - wr0, ic0 - wc0 : ic1 - wc0]
            view = rgb[ir0 - r0 : ir1 - r0, ic0 - c0 : ic1 - c0]
            view[known == FREE] = KNOWN_FREE
            view[known == OCCUPIED] = KNOWN_OCCUPIED
            if state.score is not None:
                # Point scores (TFP puts each cue on one cell) are widened by SCORE_DILATION_M to be seen.
                size = 2 * int(round(SCORE_DILATION_M / self.scene.grid.resolution_m)) + 1
                wide = ndimage.grey_dilation(state.score, size=(size, size))
                score = wide[ir0 - wr0 : ir1 - wr0, ic0 - wc0 : ic1 - wc0].astype(np.float64) / 255.0
                hot = score > 0
                if hot.any():
                    alpha = (0.25 + 0.55 * score[hot])[:, None]
                    view[hot] = (1 - alpha) * view[hot] + alpha * heat_colour(score[hot])
        f = state.frontiers
        if len(f) and not self.overlay_prior:
            f = f[(f[:, 0] >= r0) & (f[:, 0] < r1) & (f[:, 1] >= c0) & (f[:, 1] < c1)]
            rgb[f[:, 0] - r0, f[:, 1] - c0] = FRONTIER
        for view in state.registered:
            c = view.cells
            c = c[(c[:, 0] >= r0) & (c[:, 0] < r1) & (c[:, 1] >= c0) & (c[:, 1] < c1)] - (r0, c0)
            alpha = 1.0 if view.used else 0.45
            rgb[c[:, 0], c[:, 1]] = (1 - alpha) * rgb[c[:, 0], c[:, 1]] + alpha * np.asarray(REGISTERED, dtype=np.float64)
        if state.tracked is not None:
            c = state.tracked
            c = c[(c[:, 0] >= r0) & (c[:, 0] < r1) & (c[:, 1] >= c0) & (c[:, 1] < c1)] - (r0, c0)
            rgb[c[:, 0], c[:, 1]] = TRACKED
        for cells, colour in self._changed:
            rgb[cells[:, 0], cells[:, 1]] = colour
        out: NDArray[np.uint8] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
        return out

    def _map_image(self, state: FrameState) -> Image.Image:
        raster = np.ascontiguousarray(self._raster(state)[::-1])
        img = Image.fromarray(raster, "RGB")
        resample = Image.Resampling.NEAREST if self.scale >= 1 else Image.Resampling.BOX
        img = img.resize((self.map_w, self.map_h), resample)
        self._markers(ImageDraw.Draw(img), state)
        return img

    def _markers(self, d: ImageDraw.ImageDraw, state: FrameState) -> None:
        dot = max(2.5, 0.15 * self.metres_px(1.0))
        line = max(1, int(round(min(3.0, 0.4 * self.scale + 0.6))))
        traversal = self.spec.traversal
        if self.overlay_prior and traversal is not None:
            for poses, colour in ((traversal.true_poses, ROUTE_TRUE), (traversal.estimated_poses, ROUTE_ESTIMATED)):
                d.line([tuple(p) for p in self.world_px([pose[:2] for pose in poses])], fill=colour, width=max(2, line), joint="curve")
        # Prior disks and predicted PVPs.
        for (px, py), k in zip(self.prior.predictions_xy, self.prior.k_m, strict=True):
            u, v = self.world_px((px, py))
            rad = self.metres_px(k)
            if rad >= 1:
                d.ellipse([u - rad, v - rad, u + rad, v + rad], outline=PRIOR, width=line)
            d.line([u - dot, v - dot, u + dot, v + dot], fill=PRIOR, width=line + 1)
            d.line([u - dot, v + dot, u + dot, v - dot], fill=PRIOR, width=line + 1)
        for view in state.registered:
            if not (view.used or view.tracked):
                continue
            colour = REGISTERED if view.used else TRACKED
            u, v = self.world_px(view.centre_xy)
            rad = self.metres_px(view.radius_m)
            if rad >= 1:
                d.ellipse([u - rad, v - rad, u + rad, v + rad], outline=colour, width=line)
            d.line([u - dot, v, u + dot, v], fill=colour, width=line + 1)
            d.line([u, v - dot, u, v + dot], fill=colour, width=line + 1)
        if self.spec.change is not None:
            self._moved(d, self.spec.change, line)
        # True target boxes and PVPs.
        for t in self.spec.targets:
            (cx, cy), (sx, sy) = t.target_xy, t.target_size_xy
            (u0, v0), (u1, v1) = self.world_px([(cx - sx / 2, cy + sy / 2), (cx + sx / 2, cy - sy / 2)])
            d.rectangle([u0, v0, max(u1, u0 + 1), max(v1, v0 + 1)], outline=TARGET, width=line + 1)
            u, v = self.cell_px(t.pvp_cell)
            d.ellipse([u - dot, v - dot, u + dot, v + dot], fill=TARGET)
        # Path so far and start.
        if len(state.trajectory) >= 2:
            d.line([tuple(p) for p in self.cell_px(state.trajectory)], fill=PATH, width=line, joint="curve")
        u, v = self.cell_px(self.spec.start_cell)
        d.rectangle([u - dot, v - dot, u + dot, v + dot], outline=PATH, width=line)
        # Subgoal.
        if state.subgoal is not None:
            u, v = self.cell_px(state.subgoal)
            r = dot * 1.6
            d.polygon([(u, v - r), (u + r, v), (u, v + r), (u - r, v)], outline=SUBGOAL, width=line + 1)
        # Robot and heading.
        u, v = self.cell_px(state.cell)
        r = max(3.0, self.metres_px(0.18))
        hl = max(2.5 * r, self.metres_px(0.5))
        d.line([u, v, u + hl * math.cos(state.yaw_rad), v - hl * math.sin(state.yaw_rad)], fill=ROBOT, width=line + 1)
        d.ellipse([u - r, v - r, u + r, v + r], fill=ROBOT)

    def _box_px(self, bounds_xy: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """Pixel (u0, v0, u1, v1) of a world box (x_min, y_min, x_max, y_max), v0 <= v1."""
        x0, y0, x1, y1 = bounds_xy
        (u0, v0), (u1, v1) = self.world_px([(x0, y1), (x1, y0)])
        return float(u0), float(v0), float(max(u1, u0 + 1)), float(max(v1, v0 + 1))

    def _moved(self, d: ImageDraw.ImageDraw, record: ChangeRecord, line: int) -> None:
        """The change's objects: old boxes dashed, new boxes solid, removed ones crossed."""
        for m in record.objects:
            u0, v0, u1, v1 = self._box_px(m.old_bounds_xy)
            corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1), (u0, v0)]
            for (a, b), (c, e) in zip(corners[:-1], corners[1:], strict=True):
                n = max(1, int(math.hypot(c - a, e - b) / (2 * DASH_PX)))
                for k in range(n):
                    t0, t1 = k / n, (k + 0.5) / n
                    d.line([a + (c - a) * t0, b + (e - b) * t0, a + (c - a) * t1, b + (e - b) * t1], fill=MOVED, width=line)
            if m.new_bounds_xy is None:
                d.line([u0, v0, u1, v1], fill=MOVED, width=line)
                d.line([u0, v1, u1, v0], fill=MOVED, width=line)
            else:
                d.rectangle(list(self._box_px(m.new_bounds_xy)), outline=MOVED, width=line + 1)

    def draw(self, state: FrameState, title: str | None = None) -> NDArray[np.uint8]:
        """The frame as an ``(H, W, 3)`` uint8 array; H and W are the same for every frame."""
        canvas = Image.new("RGB", (self.width, self.height), BACKGROUND)
        canvas.paste(self._map_image(state), (self.x0, self.TITLE_PX))
        d = ImageDraw.Draw(canvas)
        head, _, sub = (title if title is not None else self.title(state)).partition("\n")
        d.text((6, 3), head, fill=TEXT, font=self._font)
        d.text((6, 21), sub, fill=TEXT, font=self._font_small)
        for i, entries in enumerate(self.legend):
            x, y = 6, self.map_h + self.TITLE_PX + i * self.LEGEND_PX + 4
            for name, colour in entries:
                d.rectangle([x, y + 2, x + 9, y + 11], fill=colour)
                x += 13
                d.text((x, y), name, fill=TEXT, font=self._font_small)
                x += int(d.textlength(name, font=self._font_small)) + 12
        frame: NDArray[np.uint8] = np.asarray(canvas, dtype=np.uint8).copy()
        return frame

    def title(self, state: FrameState) -> str:
        """``planner | decision i | path p m | status`` over ``workspace | episode | K | shortest``."""
        if state.success:
            status = "success"
        elif state.final:
            status = "failed"
        else:
            status = "searching"
        head = f"{self.planner} | decision {state.decision} | path {state.path_m:.1f} m | {status}"
        ks = ", ".join(f"{k:.2f}" for k in self.prior.k_m)
        name = self.spec.workspace if is_generated(self.spec.workspace) else Path(self.spec.workspace).name
        sub = f"{name} | episode {self.spec.episode} (seed {self.spec.seed}) | K {ks} m | shortest {self.spec.shortest_m:.1f} m"
        if self.overlay_prior:
            sub += f" | {self.spec.prior_model} prior over the truth"
        return f"{head}\n{sub}"


def episode_crop(
    scene: Scene, spec: EpisodeSpec, prior: Prior, states: Sequence[FrameState], margin_m: float = MARGIN_M, overlay_prior: bool = False
) -> Crop:
    """The part of the plane an episode's frames need: every known window, the start, the targets,
    the true PVPs and the prior disks, plus ``margin_m``; it may reach past the grid. With
    ``overlay_prior`` also the prior's occupied cells and a mapped prior's earlier route, true and
    estimated."""
    frame = scene.grid.frame
    boxes: list[Crop] = [s.window for s in states]
    if overlay_prior:
        walls = np.argwhere(prior.grid.cells == OCCUPIED)
        if len(walls):
            boxes.append((int(walls[:, 0].min()), int(walls[:, 0].max()) + 1, int(walls[:, 1].min()), int(walls[:, 1].max()) + 1))
        if spec.traversal is not None:
            for poses in (spec.traversal.true_poses, spec.traversal.estimated_poses):
                cells = frame.world_to_cell(np.array([p[:2] for p in poses]))
                boxes.append((int(cells[:, 0].min()), int(cells[:, 0].max()) + 1, int(cells[:, 1].min()), int(cells[:, 1].max()) + 1))
    r, c = spec.start_cell
    boxes.append((r, r + 1, c, c + 1))
    for t in spec.targets:
        (cx, cy), (sx, sy) = t.target_xy, t.target_size_xy
        (a0, b0), (a1, b1) = frame.world_to_cell([(cx - sx / 2, cy - sy / 2), (cx + sx / 2, cy + sy / 2)])
        boxes.append((int(a0), int(a1) + 1, int(b0), int(b1) + 1))
        boxes.append((t.pvp_cell[0], t.pvp_cell[0] + 1, t.pvp_cell[1], t.pvp_cell[1] + 1))
    for (px, py), k in zip(prior.predictions_xy, prior.k_m, strict=True):
        (a0, b0), (a1, b1) = frame.world_to_cell([(px - k, py - k), (px + k, py + k)])
        boxes.append((int(a0), int(a1) + 1, int(b0), int(b1) + 1))
    pad = int(math.ceil(margin_m / frame.resolution_m))
    arr = np.array(boxes)
    return int(arr[:, 0].min() - pad), int(arr[:, 1].max() + pad), int(arr[:, 2].min() - pad), int(arr[:, 3].max() + pad)


# --------------------------------------------------------------------------------------------------
# Files


def encode_png(frame: NDArray[np.uint8]) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(frame, "RGB").save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def encode_gif(frames: Sequence[NDArray[np.uint8]], frame_ms: int = GIF_FRAME_MS, last_ms: int = GIF_LAST_FRAME_MS) -> bytes:
    """An animated, looping GIF; every frame gets its own adaptive palette."""
    if not frames:
        raise ValueError("no frames to encode")
    images = [Image.fromarray(f, "RGB").quantize(colors=255, method=Image.Quantize.MEDIANCUT) for f in frames]
    durations = [frame_ms] * (len(images) - 1) + [last_ms]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0, disposal=1)
    return buf.getvalue()


def write_frames(path: str | Path, frames: Sequence[NDArray[np.uint8]]) -> Path:
    """Write ``frames`` as an animated GIF, or the last one as a PNG, by the suffix of ``path``; atomic."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise AlconError("output must end in .gif or .png", source=path)
    if not path.parent.is_dir():
        raise AlconError("folder does not exist", source=path.parent)
    data = encode_gif(frames) if suffix == ".gif" else encode_png(frames[-1])
    atomic_write_bytes(path, data)
    return path


# --------------------------------------------------------------------------------------------------
# Episodes


@dataclass(frozen=True)
class RenderResult:
    """What :func:`render_episode` did."""

    path: Path
    """The file written."""
    frames: int
    """Frames drawn (one per decision plus the final one)."""
    row: EpisodeRow
    """The episode's ``episodes.sqlite`` row."""


def record_episode(config: Any, spec: EpisodeSpec, planner: str) -> tuple[list[FrameState], EpisodeRow]:
    """Run one episode and keep a :class:`FrameState` per decision plus the final state.

    The overlay is the planner's declared :meth:`~alcon.planners.base.Planner.score_map`, which
    leaves its random streams alone, so the episode is exactly the benchmark's.
    """
    from alcon.eval.runner import run_episode

    states: list[FrameState] = []

    def trace(step: Step) -> None:
        score = None if step.planner is None else step.planner.score_map(step.decision.obs)
        registered = () if step.choice is None else registered_views(step.choice.registrations)
        tracking = None if step.choice is None else step.choice.tracking
        tracked = None if tracking is None else np.asarray(tracking.window_cells, dtype=np.int64).reshape(-1, 2)
        states.append(snapshot(step.sim, step.decision, step.choice.subgoal if step.choice else None, score, final=step.final,
                               registered=registered, tracked=tracked))

    row = run_episode(config, spec, planner, trace=trace)
    return states, row


def render_episode(
    config: Any,
    spec: EpisodeSpec,
    planner: str,
    out: str | Path,
    max_px: int = MAX_IMAGE_PX,
    progress: Callable[[int], None] | None = None,
    overlay_prior: bool = False,
) -> RenderResult:
    """Run ``planner`` on ``spec`` (a :class:`~alcon.eval.runner.RunConfig` ``config``) and write
    ``out``: a GIF with one frame per decision, or a PNG of the final frame; ``overlay_prior`` draws
    the prior's walls over the truth's (:class:`EpisodeCanvas`)."""
    from alcon.eval.runner import episode_scene, scene_for

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise AlconError("output must end in .gif or .png", source=out)
    if not out.parent.is_dir():
        raise AlconError("folder does not exist", source=out.parent)
    states, row = record_episode(config, spec, planner)
    scene = episode_scene(spec, config.episode, config.furnish_seed, config.robot)  # the world it runs in (SPEC §4.2)
    prior = spec.prior(scene_for(spec.workspace, config.furnish_seed, config.robot))
    crop = episode_crop(scene, spec, prior, states, overlay_prior=overlay_prior)
    canvas = EpisodeCanvas(scene, spec, prior, planner, crop, max_px, overlay_prior=overlay_prior,
                           registered=any(s.registered or s.tracked is not None for s in states))
    keep = states if out.suffix.lower() == ".gif" else states[-1:]
    frames = []
    for i, state in enumerate(keep):
        frames.append(canvas.draw(state))
        if progress is not None:
            progress(i)
    write_frames(out, frames)
    return RenderResult(out, len(frames), row)
