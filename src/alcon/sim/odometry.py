"""Odometry drift along the earlier route, and the covariance it predicts (SPEC §4.1).

Each step between two true poses is read as the three odometry parameters of Thrun, Burgard &
Fox, *Probabilistic Robotics* §5.4: a turn ``rot1`` toward the next position, a straight
``trans`` and a turn ``rot2`` to the next heading. The estimate composes them with zero-mean
Gaussian errors of variance

- ``rot1``: α1·rot1² + α2·trans²,
- ``trans``: α3·trans² + α4·(rot1² + rot2²),
- ``rot2``: α1·rot2² + α2·trans²,

plus a per-episode systematic heading bias ``b`` (rad/m, a wheel-radius mismatch): every step
turns an extra ``b·trans``, half before and half after its straight part, which is the chord of
an arc of curvature ``b`` (the book subtracts its noise draw; the sign of a zero-mean draw is
immaterial). The variances are per increment, so the α's hold for the route's step length
(:data:`alcon.sim.route.RouteConfig.step_m`, 0.25 m): halving the step would halve the variance
per metre of the random drift (not of the bias).

**Anchor.** The prior is exact where the robot stands now: the estimate is the chain of noisy
increments placed so that its *final* pose equals the true final pose (the episode's start). The
estimated pose at index ``k`` is therefore ``x_N ⊕ (T_k ⊕ … ⊕ T_{N-1})⁻¹``, the end pose composed
with the inverse of the noisy relative pose from ``k`` to the end; only the steps after ``k``
move it. Its covariance (:func:`pvp_covariance`) is that relative pose's, linearised at the true
poses and written in the world (map) frame, where the planner reads K. Rotating a covariance
does not change its eigenvalues, so K is the same in the start pose's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.errors import AlconError

CHI2_2DOF_95: float = 5.991
"""The 95% quantile of χ² with 2 degrees of freedom: K = sqrt(this · λ_max(Σ_xy)) (SPEC §1)."""

STILL_M: float = 1e-9
"""A step shorter than this is a turn on the spot: its ``rot1`` is 0 and ``rot2`` the whole turn
(the direction of travel is undefined there)."""


@dataclass(frozen=True)
class OdometryConfig:
    """The odometry error model (SPEC §4.1). [ours] The defaults put the mean K at 1.2 m after
    30 m of travel and 4.7 m after 150 m on the procedural homes' routes (3.1 m over L ~ U[30,
    150], 95% of episodes within the paper's 0.5–6 m). The heading bias dominates: in a home the
    lever arm of a heading error is bounded by the home's size, so only the bias's error grows
    as fast as L (K ∝ L; random-walk terms give K ∝ sqrt(L)), and no choice of α's spans 0.5–6 m
    in the mean alone."""

    alpha1: float = 1e-4
    """α1 (rad²/rad²): rotation variance per squared turn (a turn's error has an sd of 1% of it)."""
    alpha2: float = 3e-5
    """α2 (rad²/m²): variance of each of a step's two turns per squared length of the step
    (heading sd 2.2° after 100 m of 0.25 m steps)."""
    alpha3: float = 2e-3
    """α3 (m²/m²): translation variance per squared translation (length sd 0.22 m after 100 m)."""
    alpha4: float = 1e-4
    """α4 (m²/rad²): translation variance per squared turn, rot1² + rot2² (1.6 cm for a 90° turn)."""
    heading_bias_sd_rad_per_m: float = 2.8e-3
    """Standard deviation of the per-episode heading bias b ~ N(0, sd²), in rad per metre travelled
    (0.16°/m: a 0.08% wheel-radius mismatch on a 0.3 m track)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                raise AlconError(f"odometry {f.name.replace('_', '-')} must be a finite number >= 0, got {value}")


@dataclass(frozen=True, eq=False)
class OdometrySample:
    """One draw of the odometry estimate of a route."""

    world_poses: NDArray[np.float64]
    """``(n, 3)`` estimated poses (x m, y m, yaw rad in [-π, π)), anchored at the true final pose."""
    heading_bias_rad_per_m: float
    """The episode's heading bias b that was drawn."""


def wrap_rad(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [-π, π)."""
    out: NDArray[np.float64] = (np.asarray(angle, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi
    return out


def _poses(world_poses: ArrayLike) -> NDArray[np.float64]:
    poses = np.asarray(world_poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) < 1:
        raise ValueError(f"poses must be an (n, 3) array of x, y, yaw, got shape {poses.shape}")
    return poses


def odometry_increments(world_poses: ArrayLike) -> NDArray[np.float64]:
    """``(n - 1, 3)`` odometry parameters ``(rot1 rad, trans m, rot2 rad)`` of each step of ``(n, 3)`` poses."""
    poses = _poses(world_poses)
    d = np.diff(poses[:, :2], axis=0)
    trans = np.hypot(d[:, 0], d[:, 1])
    turn = wrap_rad(np.diff(poses[:, 2]))
    still = trans < STILL_M
    rot1 = np.where(still, 0.0, wrap_rad(np.arctan2(d[:, 1], d[:, 0]) - poses[:-1, 2]))
    rot2 = wrap_rad(turn - rot1)
    return np.stack([rot1, trans, rot2], axis=-1)


def increment_variances(increments: NDArray[np.float64], config: OdometryConfig) -> NDArray[np.float64]:
    """``(m, 3)`` variances of the ``(rot1, trans, rot2)`` errors of each step (Probabilistic Robotics §5.4)."""
    r1, t, r2 = increments[:, 0] ** 2, increments[:, 1] ** 2, increments[:, 2] ** 2
    return np.stack(
        [config.alpha1 * r1 + config.alpha2 * t, config.alpha3 * t + config.alpha4 * (r1 + r2), config.alpha1 * r2 + config.alpha2 * t],
        axis=-1,
    )


def dead_reckon(
    true_poses: ArrayLike, increment_error: ArrayLike | None = None, heading_bias_rad_per_m: float = 0.0
) -> NDArray[np.float64]:
    """The anchored estimate of a route: its true increments plus ``increment_error`` (``(n - 1, 3)``
    errors of rot1 rad, trans m, rot2 rad; none by default) and the heading bias, composed and
    placed so that the final pose is the true final pose (module docstring)."""
    poses = _poses(true_poses)
    true_inc = odometry_increments(poses)
    inc = true_inc
    if increment_error is not None:
        err = np.asarray(increment_error, dtype=np.float64)
        if err.shape != inc.shape:
            raise ValueError(f"increment errors must have shape {inc.shape}, got {err.shape}")
        inc = inc + err
    # The bias turns with the distance the wheels actually rolled, the true one to first order.
    half_turn = 0.5 * heading_bias_rad_per_m * true_inc[:, 1]
    rot1, trans, rot2 = inc[:, 0] + half_turn, inc[:, 1], inc[:, 2] + half_turn
    yaw = poses[0, 2] + np.concatenate([[0.0], np.cumsum(rot1 + rot2)])
    heading = yaw[:-1] + rot1
    xy = poses[0, :2] + np.concatenate([np.zeros((1, 2)), np.cumsum(trans[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1), 0)])
    # The rigid move that puts the chain's last pose on the true last pose.
    turn = poses[-1, 2] - yaw[-1]
    c, s = math.cos(turn), math.sin(turn)
    rel = xy - xy[-1]
    out = np.empty_like(poses)
    out[:, 0] = poses[-1, 0] + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = poses[-1, 1] + s * rel[:, 0] + c * rel[:, 1]
    out[:, 2] = wrap_rad(yaw + turn)
    out[-1] = poses[-1, 0], poses[-1, 1], wrap_rad(poses[-1, 2])
    return out


def sample_estimate(true_poses: ArrayLike, config: OdometryConfig, rng: np.random.Generator) -> OdometrySample:
    """One odometry estimate of the route: the heading bias, then every step's errors, drawn from ``rng``."""
    poses = _poses(true_poses)
    bias = float(rng.normal(0.0, config.heading_bias_sd_rad_per_m))
    sd = np.sqrt(increment_variances(odometry_increments(poses), config))
    err = rng.standard_normal(sd.shape) * sd
    return OdometrySample(dead_reckon(poses, err, bias), bias)


def pvp_covariance(true_poses: ArrayLike, pvp_index: int, config: OdometryConfig) -> NDArray[np.float64]:
    """``(3, 3)`` covariance of the estimated pose at ``pvp_index`` (x m, y m, yaw rad; world frame),
    linearised at the true poses, under the final-pose anchor.

    With ``x_N`` held, the errors of step ``i`` (from pose ``i`` to ``i + 1``, ``i ≥ pvp_index``)
    move the PVP's position ``p`` by ``-e_rot1·J(p - p_i) - e_trans·u_i - e_rot2·J(p - p_{i+1})``
    and its heading by ``-(e_rot1 + e_rot2)``, where ``u_i`` is the step's direction and ``J`` the
    90° turn: the rotation errors turn the earlier route about the step's ends. Summing the steps'
    independent errors is the recursion Σ_k = F Σ_{k+1} Fᵀ + G Q Gᵀ from the end back to the PVP,
    unrolled. The heading bias is one draw shared by every step, so it enters as one column, the
    sum of its half turns' columns, with variance sd²: as independent per-step noise it would
    understate the bend it makes by about sqrt(steps).
    """
    poses = _poses(true_poses)
    n = len(poses)
    if not 0 <= pvp_index < n:
        raise ValueError(f"pvp_index must be in [0, {n}), got {pvp_index}")
    after = poses[pvp_index:]
    if len(after) < 2:
        return np.zeros((3, 3))
    inc = odometry_increments(after)
    var = increment_variances(inc, config)
    p = after[0, :2]
    lever_from = p - after[:-1, :2]  # p - p_i
    lever_to = p - after[1:, :2]  # p - p_{i+1}
    direction = after[:-1, 2] + inc[:, 0]
    m = len(inc)
    g = np.zeros((m, 3, 3))
    # -J v = (v_y, -v_x)
    g[:, 0, 0], g[:, 1, 0], g[:, 2, 0] = lever_from[:, 1], -lever_from[:, 0], -1.0
    g[:, 0, 1], g[:, 1, 1] = -np.cos(direction), -np.sin(direction)
    g[:, 0, 2], g[:, 1, 2], g[:, 2, 2] = lever_to[:, 1], -lever_to[:, 0], -1.0
    cov: NDArray[np.float64] = np.einsum("mij,mj,mkj->ik", g, var, g)
    bias_column = np.einsum("m,mi->i", 0.5 * inc[:, 1], g[:, :, 0] + g[:, :, 2])
    cov += config.heading_bias_sd_rad_per_m**2 * np.outer(bias_column, bias_column)
    return cov


def radius95_m(covariance: ArrayLike) -> float:
    """K = sqrt(5.991·λ_max(Σ_xy)): the radius of the 95% error ellipse's circumscribing circle (SPEC §4.1)."""
    cov = np.asarray(covariance, dtype=np.float64)
    top = float(np.linalg.eigvalsh(cov[:2, :2])[-1])
    return math.sqrt(CHI2_2DOF_95 * max(top, 0.0))
