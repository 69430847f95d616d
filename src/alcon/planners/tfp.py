"""``tfp``: the training-free semantic frontier planner (SPEC §7–§8; paper §TFP, after StructNav).

For each reachable frontier cluster f of the decision:

- ``u_sem(f) = Σ_o w(f, o)·s_o / Σ_o w(f, o)``: the mean similarity to the target of every detected
  object and room cue o, weighted by ``w = 1 / max(‖c_f − x_o‖, 0.5 m)``, the Euclidean distance
  from the cluster's centroid c_f to the cue's centre x_o. ``s_o = clip(max_t sim(label_o, t) +
  ε_o, 0, 1)``: the best candidate target (multi-PVP), plus the episode's score noise ε_o (see
  :mod:`alcon.semantics.score_map`). **[ours]** Negative cosines count as 0, as on the score map;
  the target label's own instances are cues too (s ≈ 1), as SPEC §3 asks.
- ``u_geo(f) = size_m / max(geodesic_m, 1 m)``, with clusters under 0.5 m counting as size 0.
- Each is normalised to sum to 1 over the clusters and ``u = w_geo·u_geo + (1 − w_geo)·u_sem``,
  ``w_geo = 0.1``. With no semantic evidence yet (no cue, or all s = 0), ``u = u_geo``.
- The argmax cluster (first on ties) is chosen; the subgoal is its goal cell (its reachable cell
  nearest the centroid) and p_M, ``Choice.points_xy["p_M"]``, is its centroid in metres, for the ON
  monitor (SPEC §9).

A detected instance of a target label is approached directly before any of this (the
:class:`~alcon.planners.base.Planner` behaviour).

**[ours] Vocabulary warm-up.** On the first reset, the planner embeds the detector's label space
(the packaged object table's labels and the room types of the shared maps) in one batch, so the
model is loaded at most once per process, before the first decision, and not at all when the disk
cache already holds them. A label outside that vocabulary is embedded when first seen.
"""

from __future__ import annotations

import copy
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planning.decision import Decision, Subgoal
from alcon.planning.frontiers import FrontierCluster
from alcon.semantics.score_map import SIM_NOISE_SIGMA, ScoreNoise, cue_similarities, tfp_score_map
from alcon.sim.detection import Detection
from alcon.sim.observation import Observation


@dataclass(frozen=True)
class TfpConfig:
    """Parameters of the TFP frontier utility."""

    w_geo: float = 0.1
    """Weight of the geometric utility after phase 1 [paper]."""
    min_size_m: float = 0.5
    """Frontier clusters shorter than this have geometric utility 0 [StructNav / explore_lite]."""
    min_distance_m: float = 1.0
    """Floor of the geodesic distance in u_geo."""
    min_object_distance_m: float = 0.5
    """Floor of the frontier-to-cue distance in the 1/distance weights [ours]."""
    sim_noise_sigma: float = SIM_NOISE_SIGMA
    """Per-episode, per-detection Gaussian offset on the similarity; 0 turns the noise off [ours]."""
    use_rooms: bool = True
    """Whether room cues count as semantic evidence, like objects [paper: 'detected kitchen']."""


@dataclass(frozen=True, eq=False)
class TfpUtilities:
    """The utilities of one decision, one entry per cluster of ``clusters``."""

    clusters: list[FrontierCluster]
    centroids_xy: NDArray[np.float64]
    """``(m, 2)`` cluster centroids (m)."""
    u_geo: NDArray[np.float64]
    """Normalised geometric utility (sums to 1, or all 0)."""
    u_sem: NDArray[np.float64]
    """Normalised semantic utility (sums to 1; all 0 without semantic evidence)."""
    u: NDArray[np.float64]
    """The combined utility that is maximised."""
    semantic: bool
    """Whether semantic evidence took part."""

    @property
    def best(self) -> int:
        return int(np.argmax(self.u))


def _normalised(v: NDArray[np.float64]) -> NDArray[np.float64]:
    total = float(v.sum())
    return v / total if total > 0 else np.zeros_like(v)


VOCABULARY_ROOM_TYPES: tuple[str, ...] = (
    "kitchen", "living room", "bedroom", "bathroom", "restroom", "washing room", "entrance",
    "corridor", "walk-in closet", "balcony", "office",
)  # fmt: skip
"""Room types of the shared maps and the generator (data README §1.4), embedded at warm-up."""


def vocabulary() -> list[str]:
    """The labels the detector can report: object-table labels, sidecar fixtures and room types."""
    labels: list[str] = []
    try:
        from alcon.world.object_table import ROOM_TYPE_TO_TABLE, load_object_table

        labels += [t.label for t in load_object_table()]
        labels += list(ROOM_TYPE_TO_TABLE)
    except Exception:  # the vocabulary is an optimisation only
        pass
    labels += ["toilet", "bathtub", "wash basin", "kitchen counter", "closet", "stairs"]
    labels += list(VOCABULARY_ROOM_TYPES)
    return [lab for lab in dict.fromkeys(labels) if lab != "unknown"]


class TrainingFreePlanner(Planner):
    """[paper, after StructNav] Frontier choice by semantic + geometric utility (SPEC §8)."""

    name = "tfp"

    def __init__(self, config: TfpConfig = TfpConfig(), similarity: Any = None):
        self.config = config
        self._similarity = similarity
        self._warmed = False
        self.noise = ScoreNoise(None, 0.0)

    @property
    def similarity(self) -> Any:
        """The similarity in use: the one given, else the process-wide real MiniLM model."""
        if self._similarity is None:
            from alcon.semantics.embeddings import default_similarity

            self._similarity = default_similarity()
        return self._similarity

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        # A child stream: the noise never moves ``rng``, which the runner's phase-1 RF shares.
        try:
            noise_rng = rng.spawn(1)[0]
        except (AttributeError, TypeError, ValueError):  # a generator without a seed sequence
            noise_rng = np.random.default_rng(zlib.crc32(repr(rng.bit_generator.state).encode()))
        self.noise = ScoreNoise(noise_rng, self.config.sim_noise_sigma)
        sim = self.similarity
        if not self._warmed and hasattr(sim, "warm"):
            sim.warm([*vocabulary(), *obs.target_labels])
        self._warmed = True

    # ------------------------------------------------------------------ semantics

    def cues(self, obs: Observation) -> list[Detection]:
        """The detections used as semantic evidence."""
        if self.config.use_rooms:
            return list(obs.detections)
        return [d for d in obs.detections if d.kind == "object"]

    def cue_similarities(self, obs: Observation, cues: Sequence[Detection] | None = None) -> NDArray[np.float64]:
        """Noisy similarity in [0, 1] of each cue to the best target label."""
        cues = self.cues(obs) if cues is None else cues
        return cue_similarities(cues, obs.target_labels, self.similarity, self.noise)

    def scores(self, obs: Observation) -> NDArray[np.uint8]:
        """The TFP score map (SPEC §8) of ``obs``, in the internal map's frame, with this episode's
        noise; draws the noise of detections seen for the first time (planning uses this)."""
        return tfp_score_map(obs.internal.frame, self.cues(obs), obs.target_labels, self.similarity, self.noise)

    def score_map(self, obs: Observation) -> NDArray[np.uint8]:
        """:meth:`scores` on a copy of the noise: the episode's own draws are left as they are."""
        return tfp_score_map(obs.internal.frame, self.cues(obs), obs.target_labels, self.similarity, copy.deepcopy(self.noise))

    # ------------------------------------------------------------------ utilities

    def utilities(self, decision: Decision) -> TfpUtilities | None:
        """Utilities of every frontier cluster of ``decision`` (None without frontiers)."""
        clusters = decision.frontiers
        if not clusters:
            return None
        c = self.config
        frame = decision.obs.internal.frame
        centroids = frame.cell_to_world(np.array([f.centroid for f in clusters], dtype=np.float64))
        size = np.array([f.size_m for f in clusters], dtype=np.float64)
        size = np.where(size < c.min_size_m - 1e-9, 0.0, size)
        dist = np.maximum(np.array([f.distance_m for f in clusters], dtype=np.float64), c.min_distance_m)
        u_geo = _normalised(size / dist)
        u_sem = np.zeros(len(clusters))
        cues = self.cues(decision.obs)
        semantic = False
        if cues:
            s = self.cue_similarities(decision.obs, cues)
            if s.sum() > 0:
                xy = np.array([d.center_xy for d in cues], dtype=np.float64)
                d = np.sqrt(((centroids[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
                w = 1.0 / np.maximum(d, c.min_object_distance_m)
                u_sem = _normalised((w @ s) / w.sum(axis=1))
                semantic = True
        u = c.w_geo * u_geo + (1.0 - c.w_geo) * u_sem if semantic else u_geo
        return TfpUtilities(clusters, centroids, u_geo, u_sem, u, semantic)

    # ------------------------------------------------------------------ planning

    def choose(self, decision: Decision) -> Choice:
        util = self.utilities(decision)
        if util is None:
            return NOTHING
        k = util.best
        p_m = (float(util.centroids_xy[k, 0]), float(util.centroids_xy[k, 1]))
        return Choice(Subgoal.at(util.clusters[k].goal), "frontier", {"p_M": p_m}, util)
