"""The one planner interface (SPEC §7) and behaviour shared by every planner.

A planner is built once per episode (the oracle is told the truth when it is built), reset with
the first observation and its own random stream, then asked at each decision. It reads only the
:class:`~alcon.sim.observation.Observation` inside the :class:`~alcon.planning.decision.Decision`.

What a planner can show travels in the :class:`Choice` it returns, never through attributes set as
a side effect: the subgoal, why it was chosen, the points behind it (p_M, p_I, p_ON, p_ALC, …) and
its belief. :meth:`Planner.score_map` is the score map it plans on, for pictures; it never moves
the planner's random streams, so watching an episode does not change it.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from alcon.planning.decision import Decision, Subgoal
from alcon.planning.prior_registration import Registration
from alcon.sim.detection import Detection
from alcon.sim.observation import Observation

if TYPE_CHECKING:  # tfp and registered build on this module
    from alcon.planners.registered import CandidateRegistration
    from alcon.planners.tfp import TfpUtilities
    from alcon.sim.episodes import EpisodeConfig, EpisodeSpec
    from alcon.sim.robot import RobotModel

APPROACH_RADIUS_M: float = 1.2
"""Approach a detected target-label object to within this distance (inside the 1.6 m success radius)."""

Reason = Literal["frontier", "approach target", "belief", "route", "recovery", "done"]
"""Why a subgoal was chosen: a frontier rule, a detected target-label object, belief mass (``alcon+``),
the way to a PVP over the prior (``alcon+reg``), the fallback after a failed prior, or nothing left
to do."""


@dataclass(frozen=True, eq=False)
class BeliefView:
    """A planner's belief over the PVP position, over a window of the internal map."""

    mass: NDArray[np.float64]
    """Unnormalised belief per cell of the window."""
    offset: tuple[int, int]
    """Full-grid cell of ``mass[0, 0]``."""


@dataclass(frozen=True, eq=False)
class Choice:
    """A planner's answer at one decision and what it can show about it."""

    subgoal: Subgoal | None
    """Where to go; None when there is nothing left to explore."""
    reason: Reason = "frontier"
    """Why."""
    points_xy: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    """Named points behind the choice (m, map frame): ``p_M`` (TFP's cluster centroid), ``p_I``
    (f_ON's output), ``p_ON`` (the monitored ON point), ``p_ALC`` (f_ALC's output) and ``p`` (the
    point that was snapped to a frontier), where the planner has them."""
    utilities: TfpUtilities | None = None
    """TFP's frontier utilities behind the choice, or None."""
    belief: BeliefView | None = None
    """The PVP belief (``alcon+``), or None."""
    registrations: tuple[CandidateRegistration, ...] = ()
    """Per candidate, the registration of its prior against the internal map behind the belief
    (``alcon+reg``); empty for a planner that registers nothing."""
    tracking: Registration | None = None
    """The registration of the prior's window around the robot that placed the route driven
    (``alcon+reg`` on an anchored prior, :mod:`~alcon.planning.prior_tracking`), or None."""

    @property
    def cell(self) -> tuple[int, int] | None:
        return None if self.subgoal is None else self.subgoal.cell


NOTHING = Choice(None, "done")
"""The answer when no subgoal is left."""


class Planner(abc.ABC):
    """Base class: given the decision's geometry and observation, choose a subgoal cell."""

    name: str
    """Registered name, as in reports (``alcon:linear`` for a rule variant)."""
    needs_truth: ClassVar[bool] = False
    """Whether the planner is told the episode's truth when it is built (the oracles): the registry
    passes the truth only to such a class, and the waypoint module refuses it (a robot has none)."""
    goes_to_detected_targets: ClassVar[bool] = True
    """Whether a detected instance of the target label is approached directly (all but ``rf``)."""

    @classmethod
    def build(cls, *, robot: RobotModel, episode: EpisodeConfig, truth: EpisodeSpec | None) -> Planner:
        """A fresh planner of a plugin class, as the registry builds it for each episode
        (:func:`~alcon.planners.registry.register_module`): ``cls()`` unless a class overrides it.
        ``robot`` is the run's robot model, ``episode`` its protocol, ``truth`` the episode's truth
        for a class that declares :attr:`needs_truth`, else None. The package's own planners are
        built by their registry factories."""
        return cls()

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        """Start an episode. ``rng`` is the planner's own stream."""
        self.rng = rng
        self._approached: set[tuple[str, int]] = set()

    def plan(self, decision: Decision) -> Choice:
        """The next subgoal: a detected target-label object first, else the planner's own rule."""
        if self.goes_to_detected_targets:
            goal = self.approach_detected_target(decision)
            if goal is not None:
                return Choice(goal, "approach target")
        return self.choose(decision)

    @abc.abstractmethod
    def choose(self, decision: Decision) -> Choice:
        """The planner's own rule."""

    def score_map(self, obs: Observation) -> NDArray[np.uint8] | None:
        """The score map this planner plans on, in the internal map's frame (None: it has none).

        Calling it never moves the planner's random streams.
        """
        return None

    def approach_detected_target(self, decision: Decision) -> Subgoal | None:
        """Go to the nearest detected, not yet inspected object whose label is a target label.

        Other instances of the label are strong cues but not success (SPEC §3), so each one is
        inspected once and then left alone.
        """
        obs = decision.obs
        best: tuple[float, Subgoal, tuple[str, int]] | None = None
        for det in obs.detections:
            key = (det.kind, det.source_id)
            if det.kind != "object" or det.label not in obs.target_labels or key in self._approached:
                continue
            goal = approach_cell(decision, det)
            if goal is None:
                continue
            d = float(decision.distance_m(goal.cell))
            if d <= 0.15:  # already here and looking: it was not the target
                self._approached.add(key)
                continue
            if best is None or d < best[0]:
                best = (d, goal, key)
        return None if best is None else best[1]


def approach_cell(decision: Decision, det: Detection, radius_m: float = APPROACH_RADIUS_M) -> Subgoal | None:
    """The reachable cell nearest the robot within ``radius_m`` of a detected box, facing it."""
    frame = decision.obs.internal.frame
    cx, cy = det.center_xy
    hx, hy = det.size_xy[0] / 2, det.size_xy[1] / 2
    (r0, c0), (r1, c1) = frame.world_to_cell([[cx - hx - radius_m, cy - hy - radius_m], [cx + hx + radius_m, cy + hy + radius_m]])
    rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    cells = np.stack([rr.ravel(), cc.ravel()], axis=-1)
    dist = decision.distance_m(cells)
    xy = frame.cell_to_world(cells)
    dx = np.maximum(np.abs(xy[:, 0] - cx) - hx, 0.0)
    dy = np.maximum(np.abs(xy[:, 1] - cy) - hy, 0.0)
    ok = np.isfinite(dist) & (np.hypot(dx, dy) <= radius_m)
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, dist, np.inf)))
    look = (float(np.clip(xy[k, 0], cx - hx, cx + hx)), float(np.clip(xy[k, 1], cy - hy, cy + hy)))
    return Subgoal((int(cells[k, 0]), int(cells[k, 1])), look)
