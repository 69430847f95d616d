"""``alcon+reg``: ``alcon+`` with its prior registered against the internal map [beyond] (issue 25).

``alcon+`` (SPEC §12) keeps a belief disk of radius K around each predicted PVP and never asks
where the prior *is* relative to what the robot now sees. This planner does, at every decision
of its own: it registers each candidate's prior window against the internal map
(:func:`~alcon.planning.prior_registration.register_prior`) and then

* **re-centres** the candidate's disk on the registered PVP and **narrows** it to the
  registration's 95% radius (plus ``radius_margin_m``, at least ``min_radius_m``, at most K) when
  the registration is *good*: it fits, overlaps enough, fits nowhere else nearly as well and
  narrows the disk; the prior grid the belief reads is the registered one near the PVP;
* **keeps** alcon+'s disk when the registration is poor or says nothing;
* uses the **fitness** as a second prior-consistency signal beside alcon+'s belief mass: a
  candidate whose registration overlaps enough and fails to fit at ``inconsistent_decisions``
  decisions in a row, once three quarters of the disks' mass are searched, is dropped, and with
  every candidate dropped the prior is declared failed (recovery, SPEC §4.7), earlier than
  alcon+'s 5% of the mass alone;
* gives up a registered disk that has been searched out (its mass below alcon+'s 5% of what it
  held when first used): the candidate returns to alcon+'s disk, and that registration is not
  used again;
* values a frontier by its **route** to a registered PVP: on the internal map's known cells, the
  registered prior around the PVP and unknown space between (passable), the geodesic from the
  frontier to the PVP, beyond the octile distance, is added to that frontier's cost for that
  candidate's belief mass. A door the robot has seen closed is an obstacle of the internal map,
  so the routes through it lengthen: negative information about them (SPEC §4.2). Two options,
  off by default, go further: ``prior_routes`` lets every candidate's route cross the prior where
  the robot has not been (the prior is exact where the robot stands, SPEC §4.1), and
  ``follow_routes`` drives along the route while the robot is far from every disk. On 40 LD-ALC
  episodes (seed 4242) neither helped: 0.189 and 0.188 SPL against 0.194 without them.

On an **anchored** prior (:attr:`~alcon.sim.prior.Prior.anchored`: a mapped one, exact where the
robot starts and bent farther back, SPEC §4.1) the search is preceded by a drive along the prior's
own route (``track``):

* the robot **tracks** itself on the prior (:func:`~alcon.planning.prior_tracking.track_prior`): a
  rigid transform of the prior around it, from the identity at the start, registered again at each
  decision within a small search of the last;
* it drives the prior's shortest route (over the prior's free cells) from where it stands on the
  prior to the nearest prediction, placed in the internal map by the transform: the farthest cell of
  it that the internal map reaches by a way about as short (``oracle-map``'s rule on the placed
  route). Where the internal map cannot follow the route (a door closed since the prior), the route
  is blocked there on the prior and planned again: negative information about the routes through it;
* within ``handover_m`` of a prediction along the route, the belief search above takes over, on
  disks re-centred where the transform puts the predictions and narrowed (``tracked_k_share``).

The rest is ``alcon+``'s (:class:`~alcon.planners.belief.BeliefPlanner`), but for one option: where the
prior says K is a covariance's 95% radius (a mapped prior, :attr:`~alcon.sim.prior.Prior.k_error`),
each disk is weighed by that Gaussian (``BeliefConfig.gaussian_k``), not uniformly.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from alcon.planners.base import Choice, Planner
from alcon.planners.belief import BeliefConfig, BeliefPlanner, ScoreFn, belief_value
from alcon.planning.decision import Decision, Subgoal
from alcon.planning.prior_registration import Registration, RegistrationConfig, RigidTransform, register_prior, registered_prior, warp_prior
from alcon.planning.prior_tracking import TrackingConfig, passes, track_prior
from alcon.sim.observation import Observation
from alcon.sim.prior import Prior
from alcon.sim.robot import RobotModel
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.traversability import traversable_mask


@dataclass(frozen=True)
class RegisteredConfig:
    """Parameters of ``alcon+reg`` [beyond]."""

    belief: BeliefConfig = field(default_factory=lambda: BeliefConfig(gaussian_k=True))
    """alcon+'s own parameters, unchanged but for ``gaussian_k``: where the prior says K is a
    covariance's 95% radius (a mapped prior), the disk is weighed by that Gaussian: +0.036 SPL on
    74 LD-ALC development episodes (seed 4242), +0.010 [-0.001, +0.022] on 400 held out (seed
    2027). A rigid prior's disk stays uniform."""
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    """The registration's window, search volume, likelihood field and fitness threshold."""
    min_overlap: int = 100
    """A registration is used when at least this many window cells (10 m of wall) land on known
    internal cells: below, a stray match within a large K fits as well as the true one."""
    min_seen_share: float = 0.3
    """... and when at least this share of the window's wall cells does. [ours] A mapped prior's
    window may hold two copies of a place, mapped at either end of a drifting route; a match of
    the wrong copy sees little of the window. Of the decisions the other conditions pass
    (``benchmarks/prior_registration.py``: 16 LD-ALC episodes at change rates 0 and 0.3, seed 4242,
    where it was chosen; 16 at 0.3, seed 5151, to check), the share keeps 325 (90) whose
    registered PVP beats the prediction against 16 (28) worse by more than 0.5 m; without it,
    360 (128) against 97 (90)."""
    max_runner_up: float = 0.05
    """A registration is used when no pose farther than the registration's ``exclusion_m`` scores
    within this share of it (a repeated room or a corridor fits in two places)."""
    min_radius_m: float = 1.0
    """A narrowed disk keeps at least this radius: a mapped prior is bent within the window, and the
    PVP is a cell within 1.6 m of its landmark."""
    radius_margin_m: float = 0.5
    """Added to the registration's 95% radius, which covers the window's fit, not its bend."""
    inconsistent_decisions: int = 3
    """A candidate whose registration overlaps enough and does not fit at this many decisions in a
    row (one view's worth of moved furniture is not enough) ..."""
    inconsistent_mass: float = 0.25
    """... while the disks keep less than this share of their belief mass is dropped: the
    fitness is the second prior-consistency signal beside the belief mass, and alone it also
    flags a registration that failed (a heading error beyond ``rotation_max_deg``), not only a
    prior that did."""
    regrowth: float = 0.1
    """A candidate is registered again once the known cells within reach of its search have grown
    by this share since its last registration: a registration changes little with a few more
    views, and costs a few to tens of milliseconds."""
    routes: bool = True
    """Whether a frontier's value for a registered candidate pays the route's detour."""
    prior_routes: bool = False
    """Whether routes cross the whole prior where the internal map is unknown (its walls block,
    its free and unknown cells pass), for every candidate, registered or not: the prior is exact
    where the robot stands and bends farther back (SPEC §4.1), so its corridors lead the way out of
    the known area. False: routes only for registered candidates, over unknown space passable and
    the registered window."""
    blocked_detour_m: float = 30.0
    """The detour charged where no route reaches the registered PVP while another frontier's does:
    about a room-and-corridor's way round, finite, so that a cut-off belief still ranks its
    frontiers by distance. Where no frontier's route reaches it, none is charged."""
    route_margin_m: float = 5.0
    """Routes are searched in the box around the known area and the registered window grown by this."""
    follow_routes: bool = False
    """Whether the robot, while far from every disk, drives along the route to the nearest PVP
    (``oracle-map``'s rule on the route's map instead of the true one) rather than to alcon+'s
    frontier: the belief's value ranks frontiers by mass, the route knows the way."""
    follow_until_m: float = 2.0
    """The route is followed until the robot is this far (m, along it) beyond the disk's radius
    from the PVP; then alcon+'s search of the disk takes over."""
    follow_slack: float = 0.1
    """A cell of the route is driven to when the internal map's way there is at most this share
    (plus one cell) longer than the route's: the internal map keeps clear of unknown cells, the
    route does not."""
    follow_look_m: float = 1.0
    """On reaching a waypoint, face the route this far beyond it."""
    track: bool = True
    """Where the prior is anchored at the start (:attr:`~alcon.sim.prior.Prior.anchored`: a mapped
    prior), whether the robot tracks itself on it (:mod:`~alcon.planning.prior_tracking`) and
    drives the prior's own shortest route to the nearest predicted PVP before the belief search
    (module docstring): on 75 LD-ALC development episodes (seed 4242), +0.086 [+0.041, +0.132]
    SPL over the search alone. A rigid prior is drifted alike everywhere: nothing to track."""
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    """The tracking registration's window and search."""
    handover_m: float = 3.0
    """The prior's route is driven until the robot is this close to a predicted PVP along it; then
    the belief search takes over."""
    tracked_k_share: float = 0.3
    """At the hand-over each candidate's disk is re-centred where the transform puts its
    prediction, its K narrowed to this share of the prior's (the tracked PVP's error there is 0.23 K
    at the median, 0.65 K at the 95th percentile, on 67 development episodes; a disk of 0.65 K
    scored 0.032 less) ..."""
    tracked_min_k_m: float = 2.0
    """... but never below this: the transform is the robot's, a few metres from the PVP."""
    route_horizon_m: float = 20.0
    """The route's first this many metres are placed in the internal map (the transform holds
    near the robot)."""
    block_ahead_m: float = 1.0
    """Where the internal map cannot follow the route (a door closed since the prior), the route's
    next this many metres ..."""
    block_radius_m: float = 0.3
    """... are blocked on the prior this far around, and the route is planned again ..."""
    block_seen: bool = True
    """Whether a route is blocked as soon as the internal map has a wall on its next
    ``block_ahead_m`` beyond the farthest cell it reaches (a closed door seen from afar), not only
    once the robot stands where it cannot go on: +0.017 [+0.002, +0.033] SPL on 79 LD-ALC
    development episodes (seed 4242)."""
    max_blocks: int = 20
    """... at most this many times an episode; then the belief search takes over."""


@dataclass(frozen=True, eq=False)
class CandidateRegistration:
    """What registration did for one candidate at a decision (for pictures, ``alcon render``)."""

    registration: Registration | None
    """The registration of the candidate's prior window, or None where there was too little overlap."""
    used: bool
    """Whether it re-centred and narrowed the candidate's disk."""
    centre_xy: tuple[float, float]
    """The centre of the candidate's belief disk at this decision (m)."""
    radius_m: float
    """Its radius (m)."""
    dropped: bool
    """Whether the candidate was dropped as inconsistent with what the robot sees."""
    tracked: bool = False
    """Whether the disk's centre, unless ``used``, is the prediction as the robot's tracking on the
    prior placed it (after the hand-over of :attr:`RegisteredConfig.track`)."""


class RegisteredBeliefPlanner(BeliefPlanner):
    """``alcon+reg``: alcon+ whose belief disks follow the prior's registration (module docstring)."""

    name = "alcon+reg"

    def __init__(
        self, fallback: Planner, score_fn: ScoreFn | None = None, config: RegisteredConfig = RegisteredConfig(),
        robot: RobotModel = RobotModel(),
    ):
        super().__init__(fallback, score_fn, config.belief, robot)
        self.registered_config = config

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        n = len(obs.prior.predictions_xy)
        self._strikes = [0] * n
        self._dropped = [False] * n
        self._disks: tuple[tuple[tuple[float, float], ...], tuple[float, ...]] | None = None
        self._routes: list[Route | None] = []
        self._held: dict[int, tuple[int, Registration | None]] = {}
        self._spent: list[list[tuple[tuple[float, float], float]]] = [[] for _ in range(n)]
        self._reference: dict[int, tuple[tuple[float, float], float]] = {}
        self._belief_for: Decision | None = None
        self._searched = 0.0
        self.candidates: tuple[CandidateRegistration, ...] = ()
        """What registration did for each candidate at the last decision."""
        self.transform = RigidTransform()
        """Where the prior lies around the robot (prior to internal map), while it is tracked."""
        self._tracking = self.registered_config.track and obs.prior.anchored
        self._prior_routes: list[GeodesicField | None] | None = None
        self._blocked = np.zeros(obs.prior.grid.shape, dtype=bool)
        self._route_frame = obs.prior.grid.frame
        self._blocks = 0
        self._handed: tuple[tuple[tuple[float, float], ...], tuple[float, ...]] | None = None
        self._tracked_prior: Prior | None = None

    def choose(self, decision: Decision) -> Choice:
        if self.prior_failed:
            return self._recovery(decision)
        obs = decision.obs
        if self._tracking and self._handed is None and obs.prior.grid.frame == obs.internal.frame:
            self.transform, tracked = track_prior(self.transform, obs.internal.cells, obs.prior.grid.cells, obs.internal.frame,
                                                  obs.internal.cell_to_world(obs.cell), self.registered_config.tracking)
            route = self._drive_prior_route(decision)
            if route is not None:
                moved = tracked is not None and passes(tracked, self.registered_config.tracking)
                return replace(route, tracking=tracked if moved else None)
            self._hand_over(obs.prior)
        if self._handed is not None:
            decision = copy.copy(decision)
            decision.obs = replace(obs, prior=self._tracked(obs.prior))
        registered = self._register(decision)
        for _ in range(len(self._spent)):
            if registered is None or not self._spend(registered):
                break
            registered = self._register(decision)
        if registered is None:  # every candidate dropped: the fitness says the prior no longer holds
            self.prior_failed = True
            return replace(self._recovery(decision), registrations=self.candidates)
        choice = super().choose(registered)
        if self.registered_config.follow_routes and choice.reason == "belief":
            follow = self._follow(registered)
            if follow is not None:
                choice = replace(choice, subgoal=follow, reason="route")
        return replace(choice, registrations=self.candidates)

    def _hand_over(self, prior: Prior) -> None:
        """From now on the belief search reads each prediction where the transform puts it, its K
        narrowed (``tracked_k_share``, ``tracked_min_k_m``); the registrations held so far were of
        the prior as it came."""
        c = self.registered_config
        predictions = self.transform.apply(np.asarray(prior.predictions_xy, dtype=np.float64))
        self._handed = (tuple((float(x), float(y)) for x, y in predictions),
                        tuple(max(c.tracked_min_k_m, c.tracked_k_share * k) if math.isfinite(k) else k for k in prior.k_m))
        self._held = {}

    def _tracked(self, prior: Prior) -> Prior:
        """The prior after the hand-over: the tracked predictions and K, and around each the prior
        placed by the transform, as far as a registration of its disk may look; made again when the
        internal map's frame has grown (a robot's map)."""
        if self._tracked_prior is None or self._tracked_prior.grid.frame != prior.grid.frame:
            assert self._handed is not None
            c = self.registered_config
            cells = prior.grid.cells
            for xy, k in zip(*self._handed, strict=True):
                reach_m = min(k, c.registration.max_translation_m) + c.registration.window_radius_m + 1.0
                cells = warp_prior(cells, prior.grid.frame, self.transform, xy, reach_m)
            self._tracked_prior = Prior(Grid(cells, prior.grid.frame), self._handed[0], self._handed[1], prior.k_error, prior.anchored)
        return self._tracked_prior

    def _prior_route_fields(self, prior: Prior) -> list[GeodesicField | None]:
        """Per candidate, the geodesic field from its prediction over the prior's traversable cells
        (its unknown cells block) less those blocked; None where no such cell lies within 2 m."""
        mask = traversable_mask(prior.grid, self.robot.radius_m, unknown_blocks=True) & ~self._blocked
        graph = GridGraph.build(mask, prior.grid.resolution_m)
        free = np.argwhere(mask)
        fields: list[GeodesicField | None] = []
        for pred in prior.predictions_xy:
            cell = prior.grid.world_to_cell(np.asarray(pred, dtype=np.float64))
            if not (bool(prior.grid.frame.contains(cell)) and mask[cell[0], cell[1]]):
                if not len(free):
                    fields.append(None)
                    continue
                d2 = ((free - cell) ** 2).sum(axis=1)
                j = int(np.argmin(d2))
                if d2[j] * prior.grid.resolution_m**2 > 4.0:
                    fields.append(None)
                    continue
                cell = free[j]
            fields.append(graph.field(cell[None, :]))
        return fields

    def _drive_prior_route(self, decision: Decision) -> Choice | None:
        """The waypoint along the prior's route from where the robot stands on the prior to the
        nearest prediction, placed in the internal map by the transform: the farthest cell of its
        first ``route_horizon_m`` that the internal map reaches by a way about as short
        (``follow_slack``); None within ``handover_m`` of every prediction, where no route leaves the
        robot's prior cell (or a cell within 1 m), or once the route has been blocked ``max_blocks`` times."""
        c = self.registered_config
        obs = decision.obs
        prior = obs.prior.grid
        res = prior.resolution_m
        if self._route_frame != prior.frame:  # the robot's map has grown: its blocks are forgotten
            self._route_frame = prior.frame
            self._blocked = np.zeros(prior.shape, dtype=bool)
            self._prior_routes = None
        if self._prior_routes is None:
            self._prior_routes = self._prior_route_fields(obs.prior)
        at = prior.world_to_cell(self.transform.to_prior(obs.internal.cell_to_world(obs.cell)))
        reach = int(math.ceil(1.0 / res))
        best: tuple[float, GeodesicField, NDArray[np.int64]] | None = None
        for f in self._prior_routes:
            if f is None:
                continue
            start = at
            left_m = float(f.at(at))
            if not math.isfinite(left_m):  # the nearest cell of the route within 1 m
                lo, hi = np.maximum(at - reach, 0), np.minimum(at + reach + 1, prior.shape)
                near = np.argwhere(np.isfinite(f.distance_m[lo[0] : hi[0], lo[1] : hi[1]])) + lo
                if not len(near):
                    continue
                start = near[int(np.argmin(((near - at) ** 2).sum(axis=1)))]
                left_m = float(f.at(start))
            if best is None or left_m < best[0]:
                best = (left_m, f, start)
        if best is None or best[0] <= c.handover_m:
            return None
        left_m, f, start = best
        path = f.path_from_source(start)[::-1]  # the robot's prior cell ... the prediction
        along_m = left_m - f.distance_m[path[:, 0], path[:, 1]]
        path, along_m = path[along_m <= c.route_horizon_m], along_m[along_m <= c.route_horizon_m]
        cells = obs.internal.world_to_cell(self.transform.apply(prior.cell_to_world(path)))
        inside = obs.internal.frame.contains(cells)
        cells, along_m = cells[inside], along_m[inside]
        if not len(cells):
            return None
        dist_m = decision.distance_m(cells)
        ok = np.flatnonzero(dist_m <= (1.0 + c.follow_slack) * along_m + 2 * res)
        k = int(ok.max()) if len(ok) else -1
        n_ahead = int(round(c.block_ahead_m / res))
        ahead = cells[k + 1 : k + 1 + n_ahead]
        if k < 0 or dist_m[k] < 0.5 or (c.block_seen and (obs.internal.cells[ahead[:, 0], ahead[:, 1]] == OCCUPIED).any()):
            # the internal map does not follow the route: block it ahead and plan again
            self._blocks += 1
            if self._blocks > c.max_blocks:
                return None
            half = int(round(c.block_radius_m / res))
            first = max(k, 0)
            for r, q in path[first : min(len(path) - 1, first + n_ahead) + 1]:
                self._blocked[max(r - half, 0) : r + half + 1, max(q - half, 0) : q + half + 1] = True
            self._prior_routes = None
            return self._drive_prior_route(decision)
        look = obs.internal.cell_to_world(cells[min(len(cells) - 1, k + int(round(c.follow_look_m / res)))])
        return Choice(Subgoal.at(cells[k], (float(look[0]), float(look[1]))), "route")

    def _follow(self, decision: Decision) -> Subgoal | None:
        """The waypoint along the route to the nearest reachable PVP: the farthest cell of it
        that the internal map reaches by a way about as short; None near every disk, or where no
        route leaves the robot."""
        c = self.registered_config
        if not self._routes or self._disks is None:
            return None
        robot = np.asarray(decision.obs.cell, dtype=np.int64)
        best: tuple[float, Route] | None = None
        for route, radius in zip(self._routes, self._disks[1], strict=True):
            if route is None or route.field is None:
                continue
            local = robot - route.offset
            if not ((local >= 0).all() and (local < route.distance_m.shape).all()):
                continue
            left_m = float(route.distance_m[local[0], local[1]])
            if not np.isfinite(left_m):
                continue
            if left_m <= radius + c.follow_until_m:
                return None  # at a disk: search it
            if best is None or left_m < best[0]:
                best = (left_m, route)
        if best is None:
            return None
        left_m, route = best
        assert route.field is not None
        path = route.field.path_from_source(robot - route.offset)[::-1] + route.offset  # robot ... PVP
        along_m = left_m - route.distance_m[path[:, 0] - route.offset[0], path[:, 1] - route.offset[1]]
        res = decision.resolution_m
        ok = np.flatnonzero(decision.distance_m(path) <= (1.0 + c.follow_slack) * along_m + res)
        k = int(ok.max()) if len(ok) else 0
        if k < 1:
            return None
        j = min(len(path) - 1, k + max(1, int(round(c.follow_look_m / res))))
        x, y = decision.obs.internal.cell_to_world(path[j])
        return Subgoal.at(path[k], (float(x), float(y)))

    def update_belief(self, decision: Decision) -> NDArray[np.float64]:
        """alcon+'s belief (:meth:`BeliefPlanner.update_belief`), computed once per decision given."""
        if decision is not self._belief_for:
            super().update_belief(decision)
            self._belief_for = decision
        assert self.belief is not None
        return self.belief

    def _spend(self, view: Decision) -> bool:
        """Judge each candidate's disk on the belief of ``view``; whether a registered disk has
        been searched out: its belief mass fell below alcon+'s ``failure_mass`` share of what it held
        when first used there. The registration is then not used near there again (it matched the
        wrong place, or the PVP is not there): the candidate is back to alcon+'s disk, not given up.
        Also keeps the share of the disks' mass that the search has removed (alcon+'s evidence
        against its initial mass), which the fitness signal needs before it drops a candidate."""
        failure = self.registered_config.belief.failure_mass
        belief = self.update_belief(view)
        if self._initial_mass:
            self._searched = 1.0 - self.evidence_mass / self._initial_mass
        rr, cc = np.mgrid[0 : belief.shape[0], 0 : belief.shape[1]]
        xy = view.obs.internal.cell_to_world(np.stack([rr, cc], axis=-1) + self.belief_offset)
        spent = False
        for i, shown in enumerate(self.candidates):
            if shown.dropped or not shown.used:
                continue
            mass = float(belief[np.hypot(xy[..., 0] - shown.centre_xy[0], xy[..., 1] - shown.centre_xy[1]) <= shown.radius_m].sum())
            ref = self._reference.get(i)
            if ref is None or math.dist(ref[0], shown.centre_xy) > shown.radius_m:
                self._reference[i] = (shown.centre_xy, mass)
            elif mass < failure * ref[1]:
                self._spent[i].append((shown.centre_xy, shown.radius_m))
                del self._reference[i]
                spent = True
        return spent

    def _register(self, decision: Decision) -> Decision | None:
        """``decision`` with each kept candidate's disk re-centred and narrowed by a good
        registration, the registered prior around it, and the routes to it; None when every
        candidate is dropped."""
        c = self.registered_config
        obs = decision.obs
        prior = obs.prior
        frame = obs.internal.frame
        same_frame = prior.grid.shape == obs.internal.shape
        grid = prior.grid.cells
        centres, radii, kept, shown = [], [], [], []
        self._routes = []
        for i, (pred, k) in enumerate(zip(prior.predictions_xy, prior.k_m, strict=True)):
            reg = self._registration(obs, i, pred, k) if same_frame else None
            good = (reg is not None and reg.fits and reg.overlap >= max(c.min_overlap, c.min_seen_share * len(reg.window_cells))
                    and reg.runner_up <= c.max_runner_up and reg.radius95_m + c.radius_margin_m < k
                    and not any(math.dist(reg.registered_xy(), at) <= r for at, r in self._spent[i]))
            poor = reg is not None and reg.overlap >= c.min_overlap and not reg.fits
            self._strikes[i] = self._strikes[i] + 1 if poor else 0
            if self._strikes[i] >= c.inconsistent_decisions and self._searched >= 1.0 - c.inconsistent_mass:
                self._dropped[i] = True
            centre, radius = (pred, k)
            if good and not self._dropped[i]:
                assert reg is not None
                centre = reg.registered_xy()
                radius = min(k, max(c.min_radius_m, reg.radius95_m + c.radius_margin_m))
                grid = registered_prior(grid, frame, reg, c.registration.window_radius_m)
            tracked = self._handed is not None
            shown.append(CandidateRegistration(reg, good and not self._dropped[i], centre, radius, self._dropped[i], tracked))
            if not self._dropped[i]:
                centres.append(centre)
                radii.append(radius)
                kept.append(good)
        self.candidates = tuple(shown)
        if not centres:
            return None
        disks = (tuple(centres), tuple(radii))
        if disks != self._disks:
            self._initial_mass = None  # the monitor judges the disk it is given, as alcon+ does its first
            self._disks = disks
        if disks == (tuple(prior.predictions_xy), tuple(prior.k_m)):
            view = decision
        else:
            decision.frontiers  # noqa: B018 - computed once, shared with the copy (they do not read the prior)
            view = copy.copy(decision)
            view.obs = replace(obs, prior=Prior(Grid(grid, prior.grid.frame), disks[0], disks[1], prior.k_error, prior.anchored))
        if c.routes and same_frame:
            self._routes = [self._route_field(view, centre) if good or c.prior_routes else None
                            for centre, good in zip(centres, kept, strict=True)]
        return view

    def _registration(self, obs: Observation, i: int, pred: tuple[float, float], k: float) -> Registration | None:
        """Candidate ``i``'s registration: the last one while the internal map's known cells within
        the registration's reach of the prediction have grown by less than ``regrowth`` (the robot
        exploring elsewhere, or a few views more of what it registered), else anew."""
        r = self.registered_config.registration
        reach = int(math.ceil((min(k + r.margin_m, r.max_translation_m) + r.window_radius_m) / obs.internal.resolution_m)) + 2
        c = obs.internal.world_to_cell(pred)
        box = obs.internal.cells[max(c[0] - reach, 0) : max(c[0] + reach + 1, 0), max(c[1] - reach, 0) : max(c[1] + reach + 1, 0)]
        known = int(np.count_nonzero(box != UNKNOWN))
        held = self._held.get(i)
        if held is not None and known <= (1.0 + self.registered_config.regrowth) * held[0]:
            return held[1]
        reg = register_prior(obs.internal.cells, obs.prior.grid.cells, obs.internal.frame, pred, k, r)
        self._held[i] = (known, reg)
        return reg

    def _route_field(self, decision: Decision, centre_xy: tuple[float, float]) -> Route | None:
        """The geodesic field from a PVP over the box around the decision's window and the
        registration window around the PVP: known cells as the internal map has them, else the
        prior's (``prior_routes``; or only the registered prior's within the window radius of the
        PVP), unknown space passable, with the robot's clearance; None when the PVP stands on no
        passable cell."""
        obs = decision.obs
        res = decision.resolution_m
        centre = obs.internal.world_to_cell(centre_xy)
        half = int(math.ceil(self.registered_config.registration.window_radius_m / res))
        # Routes may leave the known area and the window: the box around both, grown by route_margin_m.
        grow = int(math.ceil(self.registered_config.route_margin_m / res))
        lo = np.maximum(np.minimum(decision.offset, centre - half) - grow, 0)
        hi = np.minimum(np.maximum(decision.offset + decision.cells.shape, centre + half + 1) + grow, obs.internal.shape)
        if self.registered_config.prior_routes:
            prior = obs.prior.grid.cells[lo[0] : hi[0], lo[1] : hi[1]]
        else:
            prior = np.full((hi[0] - lo[0], hi[1] - lo[1]), UNKNOWN, dtype=np.uint8)
            a, b = np.maximum(centre - half, lo), np.minimum(centre + half + 1, hi)
            prior[a[0] - lo[0] : b[0] - lo[0], a[1] - lo[1] : b[1] - lo[1]] = obs.prior.grid.cells[a[0] : b[0], a[1] : b[1]]
        internal = obs.internal.cells[lo[0] : hi[0], lo[1] : hi[1]]
        merged = np.where(internal != UNKNOWN, internal, prior)
        passable = traversable_mask(Grid(np.where(merged == UNKNOWN, FREE, merged).astype(np.uint8), obs.internal.frame),
                                    self.robot.radius_m, unknown_blocks=False)
        source = centre - lo
        if not (0 <= source[0] < passable.shape[0] and 0 <= source[1] < passable.shape[1]):
            return None
        if not passable[source[0], source[1]]:
            free = np.argwhere(passable)
            if not len(free):
                return None
            source = free[int(np.argmin(((free - source) ** 2).sum(axis=1)))]
        geodesic = GridGraph.build(passable, res).field(source[None, :])
        return Route(geodesic.distance_m, lo, source + lo, geodesic)

    def _value(self, decision: Decision, goals: NDArray[np.int64], dist_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """alcon+'s value, but each registered candidate's belief mass is reached from a frontier
        at that frontier's cost plus the route's detour to the candidate's registered PVP."""
        c = self.registered_config
        if not c.routes or not any(r is not None for r in self._routes):
            return super()._value(decision, goals, dist_m)
        res = decision.resolution_m
        centres, mass = self._hypotheses(res)
        cost_m = c.belief.distance_weight * dist_m + c.belief.cost_offset_m
        if not len(mass):
            return 1.0 / cost_m
        # Each hypothesis belongs to the nearest candidate disk centre.
        disk_cells = decision.obs.internal.world_to_float_cell(np.asarray(decision.obs.prior.predictions_xy))
        owner = np.argmin(((centres[:, None, :] - disk_cells[None, :, :]) ** 2).sum(axis=-1), axis=1)
        value = np.zeros(len(goals))
        for i, route in enumerate(self._routes):
            mine = owner == i
            if not mine.any():
                continue
            extra = np.zeros(len(goals)) if route is None else _detour_m(route, goals, res, c.blocked_detour_m)
            value += belief_value(goals, np.ascontiguousarray(centres[mine]), np.ascontiguousarray(mass[mine]), cost_m + extra, res)
        return value


@dataclass(frozen=True, eq=False)
class Route:
    """Geodesic distances to a registered PVP over a window of the internal map."""

    distance_m: NDArray[np.float64]
    """Per cell of the window, the route's length to the PVP (m); inf where none reaches it."""
    offset: NDArray[np.int64]
    """Full-grid cell of ``distance_m[0, 0]``."""
    source: NDArray[np.int64]
    """Full-grid cell the routes end at (the PVP's, or the passable cell nearest it)."""
    field: GeodesicField | None = None
    """The field itself, for its paths (window cells)."""


def _detour_m(route: Route, goals: NDArray[np.int64], res: float, blocked_m: float) -> NDArray[np.float64]:
    """How much longer than the octile distance the route from each full-grid goal cell to the
    PVP is (m); ``blocked_m`` where no route reaches it, and 0 everywhere when none does."""
    local = goals - route.offset
    inside = (local >= 0).all(axis=1) & (local < route.distance_m.shape).all(axis=1)
    d = np.full(len(goals), np.inf)
    d[inside] = route.distance_m[local[inside, 0], local[inside, 1]]
    delta = np.abs(goals - route.source)
    octile = (delta.max(axis=1) + (math.sqrt(2.0) - 1.0) * delta.min(axis=1)) * res
    if not np.isfinite(d).any():
        return np.zeros(len(goals))  # no route from anywhere known: the routes say nothing
    out: NDArray[np.float64] = np.where(np.isfinite(d), np.maximum(d - octile, 0.0), blocked_m)
    return out
