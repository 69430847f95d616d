"""Prior registration: where the drifted prior really lies, seen from the internal map [beyond].

A prior map arrives drifted (SPEC §4.6, §4.1): its PVP lies within K of the prediction, and a
mapped prior is bent, so no single transform aligns all of it. :func:`register_prior` aligns the
part that matters, the prior's occupied cells within ``window_radius_m`` of the predicted PVP,
with the internal map's known cells, by correlative scan-to-map matching (Olson 2009, "Real-time
correlative scan matching"; the branch-and-bound of Hess et al. 2016, Cartographer):

* **likelihood field** over the internal map: a known cell at distance d from the nearest internal
  occupied cell scores ``log(ε + (1 − ε)·exp(−d²/2σ²))``; an unknown cell ``log(u)`` (no evidence
  either way, ``u`` between a miss and a hit), or its known value where that is higher;
* **search volume**: translations of the window within ``K + margin_m`` (one cell apart) and
  rotations about the predicted PVP within ``±rotation_max_deg`` (one step moves the farthest
  window cell by one cell); a pose's score is the sum of the field at its (thinned) window cells;
* **branch and bound** (Hess et al. 2016 §V): for each rotation, a node of level h covers 2^h ×
  2^h translations and its bound reads the field max-pooled over them, so it is never below the
  score of a pose it covers and the search is exact. The nodes of the finest level within
  ``max_lookups`` are all bounded; the search descends depth first from the best bound, in
  compiled kernels (numba);
* **covariance** (Olson 2009 §IV): the second moment about the best pose of the normalised score
  distribution ``exp((score − best)/T)`` over the fine poses within ``exclusion_m`` of it, mixed
  with up to ``modes`` runner-up poses (the best beyond ``exclusion_m`` of those found before),
  each weighted alike: a prior that fits elsewhere almost as well widens it. ``T`` is the points
  of one independent observation along a wall (``correlation_m``);
* **fitness**: of the window's occupied cells that land on known internal cells (the *overlap*),
  the share within ``fit_tolerance_m`` of an internal occupied cell; a prior whose walls stand in
  the robot's free space (a changed world, a corrupted map) scores low.

:attr:`Registration.transform` is the registration as a :class:`RigidTransform` of the whole prior,
and :func:`warp_prior` places the prior by one around a point (:func:`registered_prior` around the
registered PVP; :mod:`~alcon.planning.prior_tracking` around the robot).

Pure grids in: the internal and prior cells on one :class:`~alcon.world.grid.GridFrame` (the prior
is in the internal map's frame, SPEC §7); no simulator object is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from alcon.world.grid import OCCUPIED, UNKNOWN, GridFrame


@dataclass(frozen=True)
class RegistrationConfig:
    """Parameters of :func:`register_prior` [ours]."""

    window_radius_m: float = 6.0
    """Prior cells within this distance of the predicted PVP are matched. A mapped prior bends along
    its route: 6 m holds a room and the corridor before it, while the bend across it stays under a
    cell for the median building-floor episode (heading error about 10°, rotated out by the search)."""
    margin_m: float = 1.0
    """Translation search radius beyond K: K is a 95% radius (SPEC §4.1), not a bound."""
    max_translation_m: float = 25.0
    """The translation search radius is capped here (K reaches 31 m on the LD-ALC suite, where the
    cost of a search grows with its square)."""
    rotation_max_deg: float = 30.0
    """Rotations about the predicted PVP are searched within ± this. A mapped prior's local heading
    error is the odometry's accumulated heading bias, 0.16°/m of travel (sd): on the LD-ALC suite's
    L = 30–150 m it is a few degrees to 40°, and a wider range finds more false matches."""
    likelihood_sigma_m: float = 0.15
    """σ of the likelihood field: a cell and a half, a prior wall's thickness (log-odds walls are
    1–3 cells) and the bend left within the window."""
    miss_likelihood: float = 0.05
    """ε: the likelihood of a prior wall cell landing on known free space far from any wall (an
    outlier floor, so that one moved chair does not veto a pose)."""
    unknown_likelihood: float = 0.3
    """u: the likelihood of a prior wall cell landing on an unknown cell: above a miss, below a hit,
    so a pose is neither favoured nor refused for lying in unexplored space."""
    point_spacing_m: float = 0.2
    """The window's cells are matched thinned to one per square of this side: a log-odds wall is
    1–3 cells thick, and the thinning evens out how many points a metre of wall gives (and cuts the
    cost by two to four). Fitness and overlap count every window cell."""
    correlation_m: float = 0.5
    """Length along a wall over which the prior's errors are one observation: score differences
    are divided by the points this holds (``correlation_m / point_spacing_m``), the temperature of
    the score distribution."""
    levels: int = 7
    """Most levels of the branch and bound: a node of the coarsest covers 2^(levels − 1) cells a side
    (6.4 m: the search radius of K = 5 m in 2 × 2 nodes)."""
    max_lookups: int = 6_000_000
    """The finest level whose nodes take at most this many field lookups (nodes × points) is scored
    whole, and the search descends from it (about 10 ms of compiled lookups)."""
    modes: int = 2
    """Runner-up poses searched after the best, each farther than ``exclusion_m`` from those before:
    their scores mix into the covariance (a corridor's length, a repeated room)."""
    exclusion_m: float = 1.0
    """Radius around a mode within which no other mode is sought, and of the local score surface
    (about 6σ of the likelihood field: the best pose's own peak lies within it)."""
    local_rotation_steps: int = 4
    """Rotation steps either way of the best pose in the local score surface."""
    max_node_scores: int = 20_000
    """The search for the best pose stops after scoring this many nodes (about 5 ms) with the best
    found: it is exact unless the score surface is flat, where no pose stands out anyway. A
    runner-up's search scores a quarter as many."""
    fit_tolerance_m: float = 0.15
    """A registered prior wall cell fits when an internal occupied cell lies within this distance."""
    min_points: int = 20
    """A window with fewer occupied prior cells (2 m of wall) is not registered."""
    min_overlap: int = 60
    """Fewer window cells than this on known internal cells at the best pose: too little to say (None)."""
    fitness_threshold: float = 0.5
    """A registration fits when its fitness reaches this: at most half the prior's walls that the
    robot could have seen are missing."""

    def __post_init__(self) -> None:
        if not (self.window_radius_m > 0 and self.margin_m >= 0 and self.max_translation_m >= 0):
            raise ValueError("window radius must be > 0, margin and max translation >= 0")
        if not (0.0 <= self.rotation_max_deg < 180.0):
            raise ValueError(f"rotation_max_deg must be in [0, 180), got {self.rotation_max_deg}")
        if not (0.0 < self.miss_likelihood < self.unknown_likelihood < 1.0):
            raise ValueError("likelihoods must satisfy 0 < miss < unknown < 1")
        if self.levels < 1 or self.max_lookups < 1 or self.min_points < 1 or self.min_overlap < 1:
            raise ValueError("levels, max_lookups, min_points and min_overlap must be >= 1")
        if not (self.point_spacing_m > 0 and self.correlation_m > 0 and self.likelihood_sigma_m > 0):
            raise ValueError("point spacing, correlation length and likelihood sigma must be > 0")


@dataclass(frozen=True, eq=False)
class Registration:
    """The transform that best aligns the prior's window with the internal map.

    A prior point ``p`` lands at ``pred + (dx, dy) + R(dtheta)(p − pred)``, ``pred`` the predicted
    PVP: the registered PVP is ``pred + (dx, dy)``.
    """

    predicted_xy: tuple[float, float]
    """The predicted PVP the window was centred on (m)."""
    dx_m: float
    """Translation along x (m)."""
    dy_m: float
    """Translation along y (m)."""
    dtheta_rad: float
    """Rotation about the predicted PVP (rad, counter-clockwise)."""
    covariance: NDArray[np.float64]
    """3 × 3 covariance of (dx m, dy m, dtheta rad) from the score distribution (Olson 2009 §IV)."""
    fitness: float
    """Share of the overlapping window cells within the fit tolerance of an internal wall, in [0, 1]."""
    overlap: int
    """Window cells landing on known internal cells."""
    score: float
    """Sum of the log-likelihood field at the best pose."""
    runner_up: float
    """The best pose farther than ``exclusion_m`` from it, relative to it: exp((score₂ − score)/T),
    in [0, 1]; near 1 when the prior fits two places alike (a repeated room, a long corridor)."""
    exact: bool
    """Whether the search for the best pose ended within ``max_node_scores`` (else it is the best
    found: the score surface was flat)."""
    fits: bool
    """``fitness`` reaches the config's ``fitness_threshold``."""
    window_cells: NDArray[np.int64]
    """``(n, 2)`` internal-grid cells where the window's occupied prior cells land (for pictures)."""

    def registered_xy(self, prior_xy: ArrayLike | None = None) -> tuple[float, float]:
        """Where the prior point ``prior_xy`` (m; default the predicted PVP) lies in the internal map."""
        px, py = self.predicted_xy
        x, y = (px, py) if prior_xy is None else (float(v) for v in np.asarray(prior_xy, dtype=np.float64).reshape(2))
        c, s = math.cos(self.dtheta_rad), math.sin(self.dtheta_rad)
        return (px + self.dx_m + c * (x - px) - s * (y - py), py + self.dy_m + s * (x - px) + c * (y - py))

    @property
    def transform(self) -> RigidTransform:
        """The registration as a transform of the whole prior: ``pred + d + R(p - pred) = R p + (pred + d - R pred)``."""
        px, py = self.predicted_xy
        c, s = math.cos(self.dtheta_rad), math.sin(self.dtheta_rad)
        return RigidTransform(self.dtheta_rad, px + self.dx_m - (c * px - s * py), py + self.dy_m - (s * px + c * py))

    @property
    def radius95_m(self) -> float:
        """The 95% radius of the registered PVP's position error: sqrt(5.991·λ_max(Σ_xy)) (as K, SPEC §1)."""
        return float(math.sqrt(5.991 * max(float(np.linalg.eigvalsh(self.covariance[:2, :2])[-1]), 0.0)))


@njit(cache=True, nogil=True)
def _offsets(q: NDArray[np.float64], c0r: float, c0c: float, theta: float, cols: int) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """Flat indices, in a field of ``cols`` columns, of the cells of ``q`` (offsets from the centre
    ``(c0r, c0c)``) rotated by ``theta`` (counter-clockwise in the world: row = y, col = x)."""
    cos, sin = math.cos(theta), math.sin(theta)
    out = np.empty(q.shape[0], np.int64)
    for i in range(q.shape[0]):
        r = int(math.floor(c0r + sin * q[i, 1] + cos * q[i, 0] + 0.5))
        c = int(math.floor(c0c + cos * q[i, 1] - sin * q[i, 0] + 0.5))
        out[i] = r * cols + c
    return out


@njit(cache=True, nogil=True)
def _sum_at(field: NDArray[np.float32], idx: NDArray[np.int64], base: int) -> float:  # pragma: no cover - compiled
    """``field[idx + base].sum()`` (every cell lies inside the padded field)."""
    total = 0.0
    for i in range(idx.shape[0]):
        total += field[idx[i] + base]
    return total


@njit(cache=True, nogil=True)
def _level_bounds(
    field: NDArray[np.float32], cols: int, q: NDArray[np.float64], c0r: float, c0c: float, theta0: float, dtheta: float,
    radius: int, size: int, lo: NDArray[np.int64], hi: NDArray[np.int64],
) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """Bounds of the nodes ``lo`` to ``hi`` (exclusive; rotation index, row and col node indices)
    of the level whose nodes are ``size`` cells a side; ``field`` is that level's pooled field, flat."""
    out = np.empty((hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]))
    for bj in range(lo[0], hi[0]):
        idx = _offsets(q, c0r, c0c, theta0 + bj * dtheta, cols)
        for br in range(lo[1], hi[1]):
            row = (-radius + br * size) * cols
            for bc in range(lo[2], hi[2]):
                out[bj - lo[0], br - lo[1], bc - lo[2]] = _sum_at(field, idx, row - radius + bc * size)
    return out


@njit(cache=True, nogil=True)
def _excluded(r0: int, c0: int, size: int, excluded: NDArray[np.float64], radius_cells: float) -> bool:  # pragma: no cover - compiled
    """Whether every translation of the box ``[r0, r0 + size) x [c0, c0 + size)`` lies within
    ``radius_cells`` of one of the ``excluded`` translations."""
    for k in range(excluded.shape[0]):
        far = 0.0
        for r in (r0, r0 + size - 1):
            for c in (c0, c0 + size - 1):
                far = max(far, (r - excluded[k, 0]) ** 2 + (c - excluded[k, 1]) ** 2)
        if far <= radius_cells * radius_cells:
            return True
    return False


@njit(cache=True, nogil=True)
def _descend(
    fields: NDArray[np.float32], cols: int, idx: NDArray[np.int64], j: int, radius: int, level: int, start_r: int, start_c: int,
    start_bound: float, excluded: NDArray[np.float64], exclusion_cells: float, best: NDArray[np.float64], best_pose: NDArray[np.int64],
    budget: NDArray[np.int64], stack: NDArray[np.int64], stack_b: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Depth-first branch and bound over the translations below one node of ``level`` (row and col
    node indices ``start_r``, ``start_c``) at rotation ``j``, whose window cells are the flat
    offsets ``idx``; the best child first. A node is pruned when its bound cannot beat ``best[0]``,
    which (with ``best_pose``: rotation index, row and col translation) is updated in place.
    Translations within ``exclusion_cells`` of an ``excluded`` one (row, col) are not poses. Each
    node scored spends one of ``budget[0]``; none left, it stops. ``stack`` (``(4 level + 4, 3)``)
    and ``stack_b`` are work space."""
    child_b = np.empty(4)
    child = np.empty((4, 2), np.int64)
    top = 0
    stack[0, 0], stack[0, 1], stack[0, 2], stack_b[0] = level, start_r, start_c, start_bound
    while top >= 0 and budget[0] > 0:
        h, r, c, b = stack[top, 0], stack[top, 1], stack[top, 2], stack_b[top]
        top -= 1
        if b <= best[0]:
            continue
        size = 1 << h
        if _excluded(-radius + r * size, -radius + c * size, size, excluded, exclusion_cells):
            continue
        if h == 0:  # at the finest level the bound is the score
            best[0] = b
            best_pose[0], best_pose[1], best_pose[2] = j, r - radius, c - radius
            continue
        size = 1 << (h - 1)
        n = 0
        for dr in range(2):
            cr = r * 2 + dr
            if cr * size > 2 * radius:
                continue
            for dc in range(2):
                cc = c * 2 + dc
                if cc * size > 2 * radius:
                    continue
                child_b[n] = _sum_at(fields[h - 1], idx, (-radius + cr * size) * cols - radius + cc * size)
                child[n, 0], child[n, 1] = cr, cc
                n += 1
        budget[0] -= n
        order = np.argsort(child_b[:n])  # ascending: the best child is pushed last, popped first
        for k in range(n):
            i = order[k]
            if child_b[i] > best[0]:
                top += 1
                stack[top, 0], stack[top, 1], stack[top, 2], stack_b[top] = h - 1, child[i, 0], child[i, 1], child_b[i]


@njit(cache=True, nogil=True)
def _search(
    fields: NDArray[np.float32], cols: int, q: NDArray[np.float64], c0r: float, c0c: float, theta0: float, dtheta: float,
    n_rot: int, radius: int, level: int, nodes: NDArray[np.int64], node_bounds: NDArray[np.float64], excluded: NDArray[np.float64],
    exclusion_cells: float, best: NDArray[np.float64], best_pose: NDArray[np.int64], budget: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """:func:`_descend` below each of ``nodes`` (rotation index, row and col node indices) of
    ``level``, given in descending order of their bounds, until a bound cannot beat the best
    score or the ``budget`` is spent."""
    offsets = np.empty((n_rot, q.shape[0]), np.int64)
    for j in range(n_rot):
        offsets[j] = _offsets(q, c0r, c0c, theta0 + j * dtheta, cols)
    stack = np.empty((4 * level + 4, 3), np.int64)
    stack_b = np.empty(4 * level + 4)
    for i in range(nodes.shape[0]):
        if node_bounds[i] <= best[0] or budget[0] <= 0:
            break
        j = nodes[i, 0]
        _descend(fields, cols, offsets[j], j, radius, level, nodes[i, 1], nodes[i, 2], node_bounds[i], excluded, exclusion_cells,
                 best, best_pose, budget, stack, stack_b)


@dataclass(frozen=True)
class _Volume:
    """A search volume's levels and geometry, as the compiled kernels take them."""

    fields: NDArray[np.float32]
    """``(levels, cells)`` pooled fields, flat; level 0 the likelihood field itself."""
    cols: int
    """Columns of a field."""
    points: NDArray[np.float64]
    """``(n, 2)`` window cells (row, col) relative to the predicted PVP's continuous cell."""
    centre: tuple[float, float]
    """The predicted PVP's continuous cell in the fields."""
    theta0: float
    """The first rotation (rad)."""
    dtheta: float
    """The rotation step (rad)."""
    n_rot: int
    """Rotations searched."""
    radius: int
    """Translations searched, in cells either way."""

    def bounds(self, level: int, lo: NDArray[np.int64], hi: NDArray[np.int64]) -> NDArray[np.float64]:
        """Bounds of the nodes ``lo`` to ``hi`` of ``level`` (the exact scores at level 0)."""
        return _level_bounds(self.fields[level], self.cols, self.points, self.centre[0], self.centre[1], self.theta0, self.dtheta,
                             self.radius, 1 << level, lo, hi)

    def shape(self, level: int) -> NDArray[np.int64]:
        """Nodes of ``level`` along (rotation, row, col)."""
        n_t = (2 * self.radius + (1 << level)) >> level
        return np.array([self.n_rot, n_t, n_t], dtype=np.int64)

    def search(self, level: int, order: tuple[NDArray[np.int64], NDArray[np.float64]], excluded: NDArray[np.float64],
               exclusion_cells: float, budget: int, floor: float = -np.inf) -> tuple[float, int, int, int, bool] | None:
        """The best pose (score, rotation index, row and col translation in cells, and whether the
        search was exhaustive) scoring above ``floor`` below the nodes of ``level``, ``order``
        holding them and their bounds in descending order of bound, away from the ``excluded``
        translations, or None; at most ``budget`` nodes are scored."""
        best = np.array([floor])
        pose = np.full(3, -1, np.int64)
        left = np.array([budget], dtype=np.int64)
        _search(self.fields, self.cols, self.points, self.centre[0], self.centre[1], self.theta0, self.dtheta, self.n_rot, self.radius,
                level, order[0], order[1], excluded, exclusion_cells, best, pose, left)
        return None if pose[0] < 0 else (float(best[0]), int(pose[0]), int(pose[1]), int(pose[2]), bool(left[0] > 0))


def _pooled(field: NDArray[np.float32], size: int, outside: float) -> NDArray[np.float32]:
    """``P[x] = max field[x : x + size]`` on both axes, ``outside`` beyond the edges."""
    if size == 1:
        return field
    k = size // 2  # maximum_filter's window is [x − size//2, x − size//2 + size − 1]: P[x] = M[x + k]
    padded = np.pad(field, ((0, k), (0, k)), constant_values=outside)
    m = ndimage.maximum_filter(padded, size=size, mode="constant", cval=outside)
    out: NDArray[np.float32] = m[k:, k:]
    return out


def register_prior(
    internal_cells: NDArray[np.uint8], prior_cells: NDArray[np.uint8], frame: GridFrame, predicted_pvp_xy: ArrayLike, k_m: float,
    config: RegistrationConfig = RegistrationConfig(),
) -> Registration | None:
    """Register the prior's window around ``predicted_pvp_xy`` (m) against the internal map's known
    cells (module docstring); None when the window or the overlap is too small to say anything.

    ``internal_cells`` and ``prior_cells`` are trinary grids (FREE, OCCUPIED, UNKNOWN) of one shape
    on ``frame``; translations are searched within ``min(k_m + margin_m, max_translation_m)``.
    """
    internal = np.asarray(internal_cells)
    prior = np.asarray(prior_cells)
    if internal.shape != prior.shape or internal.shape != tuple(frame.shape):
        raise ValueError(f"internal {internal.shape} and prior {prior.shape} grids must have the frame's shape {frame.shape}")
    res = frame.resolution_m
    pred = np.asarray(predicted_pvp_xy, dtype=np.float64).reshape(2)
    c0 = frame.world_to_float_cell(pred)
    # The window: the prior's occupied cells within window_radius_m of the predicted PVP.
    w = int(math.ceil(config.window_radius_m / res))
    lo = np.maximum(np.floor(c0).astype(np.int64) - w, 0)
    hi = np.minimum(np.floor(c0).astype(np.int64) + w + 2, prior.shape)
    if (hi <= lo).any():
        return None
    occ = np.argwhere(prior[lo[0] : hi[0], lo[1] : hi[1]] == OCCUPIED) + lo
    q = occ - c0
    q = q[np.hypot(q[:, 0], q[:, 1]) <= config.window_radius_m / res]
    if len(q) < config.min_points:
        return None
    d_max = max(float(np.hypot(q[:, 0], q[:, 1]).max()), 1.0)
    radius = int(math.ceil(min(max(k_m, 0.0) + config.margin_m, config.max_translation_m) / res))
    dtheta = 1.0 / d_max  # one step moves the farthest window cell by one cell
    n_half = int(math.floor(math.radians(config.rotation_max_deg) / dtheta))
    n_rot = 2 * n_half + 1
    theta0 = -n_half * dtheta
    # The exhaustive level, the covariance's: the finest whose nodes take at most max_lookups lookups.
    points = _thinned(q, config.point_spacing_m / res)
    level = 0
    while level + 1 < config.levels and _node_count(radius, n_rot, 1 << level) * len(points) > config.max_lookups:
        level += 1
    sizes = [1 << h for h in range(level + 1)]
    # The crop of the internal map every lookup of every level falls in, padded as unknown.
    reach = radius + int(math.ceil(d_max)) + 2 + sizes[-1]
    base = np.floor(c0).astype(np.int64) - reach
    span = 2 * reach + 2
    crop = np.full((span, span), UNKNOWN, dtype=np.uint8)
    g0, g1 = np.maximum(base, 0), np.minimum(base + span, internal.shape)
    if (g1 <= g0).any():
        return None
    crop[g0[0] - base[0] : g1[0] - base[0], g0[1] - base[1] : g1[1] - base[1]] = internal[g0[0] : g1[0], g0[1] : g1[1]]
    known = crop != UNKNOWN
    if int(known.sum()) < config.min_overlap:
        return None
    # The field is log(u) wherever no known cell lies within 4σ plus a node's pooling: computed on
    # the known cells' bounding box grown by that much, constant around it.
    sigma = config.likelihood_sigma_m / res
    pad = int(math.ceil(4.0 * sigma)) + sizes[-1] + 1
    rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
    b0 = np.maximum([rows[0] - pad, cols[0] - pad], 0)
    b1 = np.minimum([rows[-1] + pad + 1, cols[-1] + pad + 1], span)
    box = (slice(b0[0], b1[0]), slice(b0[1], b1[1]))
    occupied = crop[box] == OCCUPIED
    dist_cells = np.full(crop.shape, np.inf)
    if occupied.any():
        dist_cells[box] = ndimage.distance_transform_edt(~occupied)
    eps, log_u = config.miss_likelihood, math.log(config.unknown_likelihood)
    hit = np.log(eps + (1.0 - eps) * np.exp(-(dist_cells[box] ** 2) / (2.0 * sigma**2)))
    inner = np.where(known[box], hit, np.maximum(log_u, hit)).astype(np.float32)
    pooled = np.full((len(sizes), span, span), log_u, dtype=np.float32)
    for h, size in enumerate(sizes):
        pooled[h][box] = _pooled(inner, size, log_u)
    flat_fields = pooled.reshape(len(sizes), -1)
    centre = (float(c0[0] - base[0]), float(c0[1] - base[1]))
    volume = _Volume(flat_fields, span, points, centre, theta0, dtheta, n_rot, radius)
    bounds = volume.bounds(level, np.zeros(3, dtype=np.int64), volume.shape(level)).ravel()
    # Nodes that cannot put their share of min_overlap on known cells hold no pose worth the search:
    # a bound of each node's overlap (its thinned points on the known cells max-pooled over it).
    seen = _pooled(known.astype(np.float32), sizes[-1], 0.0).ravel()
    reach_bound = _level_bounds(seen, span, points, centre[0], centre[1], theta0, dtheta, radius, sizes[-1], np.zeros(3, dtype=np.int64),
                                volume.shape(level)).ravel()
    bounds[reach_bound < config.min_overlap * len(points) / len(q)] = -np.inf
    ranked = np.argsort(bounds)[::-1]
    order = (np.stack(np.unravel_index(ranked, tuple(volume.shape(level))), axis=-1).astype(np.int64), bounds[ranked])
    # The best pose; then (once its overlap is enough to say anything) runner-up modes, each at
    # least exclusion_m from those found before and worth a share of at least 1e-3 of it in the
    # covariance.
    temperature = config.correlation_m / config.point_spacing_m
    exclusion = config.exclusion_m / res
    first = volume.search(level, order, np.zeros((0, 2)), exclusion, config.max_node_scores)
    if first is None:
        return None
    best, bj, t_row, t_col, exact = first
    theta = theta0 + bj * dtheta
    t_rc = np.array([t_row, t_col], dtype=np.int64)
    # Where the window lands at the best pose; overlap and fitness.
    cos, sin = math.cos(theta), math.sin(theta)
    cr, cc = volume.centre
    rotated = np.stack([cr + sin * q[:, 1] + cos * q[:, 0], cc + cos * q[:, 1] - sin * q[:, 0]], axis=-1)
    landed = np.floor(rotated + 0.5).astype(np.int64) + t_rc
    on_known = known[landed[:, 0], landed[:, 1]]
    overlap = int(on_known.sum())
    if overlap < config.min_overlap:
        return None
    modes = [first]
    for _ in range(config.modes):
        found = volume.search(level, order, np.array([[m[2], m[3]] for m in modes], dtype=np.float64), exclusion,
                              config.max_node_scores // 4, floor=first[0] + temperature * math.log(1e-3))
        if found is None:
            break
        modes.append(found)
    fitness = float((dist_cells[landed[on_known, 0], landed[on_known, 1]] <= config.fit_tolerance_m / res).mean())
    # The covariance (Olson 2009 §IV): the exact score distribution over the fine poses within the
    # exclusion radius and local_rotation_steps of the best, mixed with the runner-up modes.
    e = int(math.ceil(exclusion))
    lo = np.maximum([bj - config.local_rotation_steps, t_row + radius - e, t_col + radius - e], 0)
    hi = np.minimum([bj + config.local_rotation_steps + 1, t_row + radius + e + 1, t_col + radius + e + 1], volume.shape(0))
    scores = volume.bounds(0, lo, hi)
    g = np.meshgrid(theta0 + np.arange(lo[0], hi[0]) * dtheta - theta, (np.arange(lo[1], hi[1]) - radius - t_row) * res,
                    (np.arange(lo[2], hi[2]) - radius - t_col) * res, indexing="ij")
    d = np.stack([g[2].ravel(), g[1].ravel(), g[0].ravel()], axis=-1)
    share = np.exp((scores.ravel() - best) / temperature)
    local = np.einsum("n,ni,nj->ij", share / share.sum(), d, d) + np.diag([res * res / 12.0, res * res / 12.0, dtheta * dtheta / 12.0])
    weights = np.array([math.exp((m[0] - best) / temperature) for m in modes])
    offsets = np.array([[(m[3] - t_col) * res, (m[2] - t_row) * res, (m[1] - bj) * dtheta] for m in modes])
    covariance = local + np.einsum("n,ni,nj->ij", weights / weights.sum(), offsets, offsets)
    return Registration(
        (float(pred[0]), float(pred[1])), float(t_rc[1] * res), float(t_rc[0] * res), float(theta), covariance, fitness, overlap,
        float(best), float(weights[1]) if len(weights) > 1 else 0.0, exact, fitness >= config.fitness_threshold, landed + base,
    )


def _node_count(radius: int, n_rot: int, size: int) -> int:
    """Nodes of the level whose nodes are ``size`` cells a side, for each of ``n_rot`` rotations."""
    return ((2 * radius + size) // size) ** 2 * n_rot


def _thinned(q: NDArray[np.float64], spacing_cells: float) -> NDArray[np.float64]:
    """One of the cells ``q`` per square of ``spacing_cells`` (the first in row-major order)."""
    if spacing_cells <= 1.0:
        return np.ascontiguousarray(q)
    key = np.floor(q / spacing_cells).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return np.ascontiguousarray(q[np.sort(first)])


@dataclass(frozen=True)
class RigidTransform:
    """``x = R(theta) p + t``: a prior point ``p`` (m) to the internal map (m)."""

    theta_rad: float = 0.0
    """Rotation (rad, counter-clockwise)."""
    tx_m: float = 0.0
    """Translation along x (m)."""
    ty_m: float = 0.0
    """Translation along y (m)."""

    def apply(self, prior_xy: ArrayLike) -> NDArray[np.float64]:
        """Where the prior points ``(..., 2)`` lie in the internal map (m)."""
        p = np.asarray(prior_xy, dtype=np.float64)
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return np.stack([c * p[..., 0] - s * p[..., 1] + self.tx_m, s * p[..., 0] + c * p[..., 1] + self.ty_m], axis=-1)

    def to_prior(self, world_xy: ArrayLike) -> NDArray[np.float64]:
        """The prior points that land at the internal map's points ``(..., 2)`` (m): the inverse."""
        x = np.asarray(world_xy, dtype=np.float64)
        dx, dy = x[..., 0] - self.tx_m, x[..., 1] - self.ty_m
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)

    def then(self, registration: Registration) -> RigidTransform:
        """This transform followed by ``registration`` (which moves its window's points further)."""
        step = registration.transform
        c, s = math.cos(step.theta_rad), math.sin(step.theta_rad)
        return RigidTransform(self.theta_rad + step.theta_rad, c * self.tx_m - s * self.ty_m + step.tx_m,
                              s * self.tx_m + c * self.ty_m + step.ty_m)


def warp_prior(prior_cells: NDArray[np.uint8], frame: GridFrame, transform: RigidTransform, centre_xy: ArrayLike,
               radius_m: float) -> NDArray[np.uint8]:
    """A copy of ``prior_cells`` (on ``frame``) with the square of half-side ``radius_m`` around
    ``centre_xy`` (m, internal map) replaced by the prior as ``transform`` places it: each cell there
    takes the value of the prior cell its centre maps back to (nearest), UNKNOWN off the grid."""
    prior: NDArray[np.uint8] = np.asarray(prior_cells, dtype=np.uint8)
    out: NDArray[np.uint8] = np.array(prior, copy=True)
    centre = frame.world_to_cell(np.asarray(centre_xy, dtype=np.float64))
    half = int(math.ceil(radius_m / frame.resolution_m))
    lo, hi = np.maximum(centre - half, 0), np.minimum(centre + half + 1, prior.shape)
    if (hi <= lo).any():
        return out
    rr, cc = np.mgrid[lo[0] : hi[0], lo[1] : hi[1]]
    source = frame.world_to_cell(transform.to_prior(frame.cell_to_world(np.stack([rr, cc], axis=-1))))
    inside = frame.contains(source)
    window = np.full(rr.shape, UNKNOWN, dtype=prior.dtype)
    window[inside] = prior[source[inside, 0], source[inside, 1]]
    out[lo[0] : hi[0], lo[1] : hi[1]] = window
    return out


def registered_prior(prior_cells: NDArray[np.uint8], frame: GridFrame, registration: Registration, radius_m: float) -> NDArray[np.uint8]:
    """A copy of ``prior_cells`` (on ``frame``) with the square of half-side ``radius_m`` around the
    registered PVP replaced by the prior as the registration places it (:func:`warp_prior`). The
    rest is the prior as it came (a mapped prior is bent: the registration holds near the window only)."""
    return warp_prior(prior_cells, frame, registration.transform, registration.registered_xy(), radius_m)
