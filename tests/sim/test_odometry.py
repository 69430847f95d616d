"""The odometry drift model and its propagated covariance (SPEC §4.1, Probabilistic Robotics §5.4).

Routes here are drawn by hand: straight lines and L-shaped corridors along the axes, whose
odometry parameters and drift can be worked out on paper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.sim.odometry import (
    CHI2_2DOF_95,
    OdometryConfig,
    dead_reckon,
    increment_variances,
    odometry_increments,
    pvp_covariance,
    radius95_m,
    sample_estimate,
    wrap_rad,
)

NONE = OdometryConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0, heading_bias_sd_rad_per_m=0.0)


def along(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Poses at ``xy`` heading toward the next point (the last keeps the last step's heading)."""
    d = np.diff(xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.column_stack([xy, np.append(yaw, yaw[-1])])


def l_corridor(far_m: float, near_m: float, step_m: float) -> NDArray[np.float64]:
    """East along y = 0 from (0, 0) to the corner (far_m, 0), then north to (far_m, near_m)."""
    far = np.column_stack([np.arange(0.0, far_m, step_m), np.zeros(round(far_m / step_m))])
    near = np.column_stack([np.full(round(near_m / step_m) + 1, far_m), np.arange(0.0, near_m + step_m / 2, step_m)])
    return along(np.concatenate([far, near]))


def rotate_about(xy: NDArray[np.float64], centre: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    d = xy - centre
    return centre + np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])


def test_odometry_parameters_of_hand_made_steps() -> None:
    poses = np.array([
        [0.0, 0.0, 0.0],  # forward 1 m, then turn left a quarter
        [1.0, 0.0, math.pi / 2],  # forward 1 m along +y
        [1.0, 1.0, math.pi / 2],  # turn on the spot to face -x
        [1.0, 1.0, math.pi],  # step sideways: 1 m along -y while facing -x
        [1.0, 0.0, math.pi],
    ])
    np.testing.assert_allclose(odometry_increments(poses), [
        [0.0, 1.0, math.pi / 2],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, math.pi / 2],
        [math.pi / 2, 1.0, -math.pi / 2],
    ], atol=1e-12)


def test_variances_are_the_books() -> None:
    config = OdometryConfig(alpha1=0.1, alpha2=0.2, alpha3=0.3, alpha4=0.4)
    var = increment_variances(np.array([[0.5, 2.0, -1.0]]), config)
    # rot1: 0.1·0.25 + 0.2·4; trans: 0.3·4 + 0.4·(0.25 + 1); rot2: 0.1·1 + 0.2·4
    np.testing.assert_allclose(var, [[0.825, 1.7, 0.9]])


def test_noise_free_odometry_reproduces_the_route() -> None:
    route = l_corridor(12.0, 8.0, 0.25)
    route[20, 2] = 2.5  # a pose facing elsewhere (the PVP faces its target)
    np.testing.assert_allclose(dead_reckon(route), route, atol=1e-9)
    sample = sample_estimate(route, NONE, np.random.default_rng(0))
    np.testing.assert_allclose(sample.world_poses, route, atol=1e-9)
    assert sample.heading_bias_rad_per_m == 0.0
    assert np.array_equal(sample.world_poses[-1], route[-1])


def test_the_estimate_is_exact_at_the_final_pose_and_moves_only_behind_the_noise() -> None:
    route = l_corridor(6.0, 4.0, 0.5)
    est = sample_estimate(route, OdometryConfig(alpha3=0.05, alpha2=0.05), np.random.default_rng(3)).world_poses
    assert np.array_equal(est[-1], route[-1])
    assert np.abs(est[:-1, :2] - route[:-1, :2]).max() > 0.05
    # An error on step 5 (pose 5 to 6) moves poses 0..5 and none after.
    err = np.zeros((len(route) - 1, 3))
    err[5, 1] = 0.1
    est = dead_reckon(route, err)
    np.testing.assert_allclose(est[6:], route[6:], atol=1e-12)
    np.testing.assert_allclose(est[:6, :2], route[:6, :2] - [0.1, 0.0], atol=1e-12)  # the step is along +x


def test_a_turn_error_at_the_corner_rotates_the_far_leg_about_the_corner() -> None:
    """12 m east, then 8 m north; the turn at the corner is misread by 0.05 rad."""
    route = l_corridor(12.0, 8.0, 0.25)
    corner = 48  # pose (12, 0), reached by step 47
    assert route[corner, 0] == 12.0 and route[corner, 1] == 0.0
    err = np.zeros((len(route) - 1, 3))
    err[corner - 1, 2] = 0.05  # rot2 of the step into the corner: the quarter turn read as pi/2 + 0.05
    est = dead_reckon(route, err)
    np.testing.assert_allclose(est[corner:], route[corner:], atol=1e-12)
    # Holding the corner, a larger left turn there puts the far leg turned clockwise about it.
    np.testing.assert_allclose(est[:corner, :2], rotate_about(route[:corner, :2], route[corner, :2], -0.05), atol=1e-12)
    np.testing.assert_allclose(est[:corner, 2], -0.05, atol=1e-12)
    # e.g. the route's first pose: 12 m west of the corner, turned 0.05 rad clockwise about it.
    np.testing.assert_allclose(est[0, :2], [12.0 - 12.0 * math.cos(0.05), 12.0 * math.sin(0.05)], atol=1e-12)


def test_a_known_heading_bias_bends_a_coarse_l_corridor() -> None:
    """Poses (0,0) (2,0) corner (4,0) (4,2) end (4,4); each 2 m step turns b·2 = beta more, half
    before and half after its straight part. Composed back from the end, by hand:
    yaw3 = pi/2 - beta, p3 = p4 - 2·u(pi/2 - beta/2); yaw2 = pi/2 - 2 beta, p2 = p3 - 2·u(pi/2 - 3 beta/2);
    step 1->2 turns pi/2 + beta: yaw1 = -3 beta, p1 = p2 - 2·u(-5 beta/2); yaw0 = -4 beta, p0 = p1 - 2·u(-7 beta/2).
    """
    b = 0.02
    beta = 2.0 * b
    route = along(np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [4.0, 2.0], [4.0, 4.0]]))

    def u(a: float) -> NDArray[np.float64]:
        return np.array([math.cos(a), math.sin(a)])

    p3 = np.array([4.0, 4.0]) - 2 * u(math.pi / 2 - beta / 2)
    p2 = p3 - 2 * u(math.pi / 2 - 3 * beta / 2)
    p1 = p2 - 2 * u(-5 * beta / 2)
    p0 = p1 - 2 * u(-7 * beta / 2)
    expected = np.array([
        [*p0, -4 * beta], [*p1, -3 * beta], [*p2, math.pi / 2 - 2 * beta], [*p3, math.pi / 2 - beta], [4.0, 4.0, math.pi / 2],
    ])
    np.testing.assert_allclose(dead_reckon(route, heading_bias_rad_per_m=b), expected, atol=1e-12)


def test_a_known_heading_bias_bends_a_fine_l_corridor() -> None:
    """12 m east, 8 m north in 0.25 m steps, bias b. Each step's chord turns beta = b·step, so the
    poses k steps back from a pose (heading h) of a straight leg lie at chord length
    step·sin(k beta/2)/sin(beta/2) in direction h - k beta/2 behind it (a geometric series).
    The far leg therefore bends about the estimated corner by -b·8 m (the near leg's heading
    error) on top of its own curvature: the far leg's chords from the corner point along
    -b·8 - k beta/2 instead of 0."""
    b, step = 0.004, 0.25
    beta = b * step
    route = l_corridor(12.0, 8.0, step)
    corner, n = 48, len(route)
    est = dead_reckon(route, heading_bias_rad_per_m=b)
    end = route[-1, :2]

    def behind(k: NDArray[np.float64], heading: float) -> NDArray[np.float64]:
        chord = step * np.sin(k * beta / 2) / math.sin(beta / 2)
        return chord[:, None] * np.column_stack([np.cos(heading - k * beta / 2), np.sin(heading - k * beta / 2)])

    k_near = np.arange(n - 1 - corner, -1, -1, dtype=np.float64)  # steps from each near-leg pose to the end
    np.testing.assert_allclose(est[corner:, :2], end - behind(k_near, math.pi / 2), atol=1e-9)
    est_corner = est[corner, :2]
    k_far = np.arange(corner, 0, -1, dtype=np.float64)  # steps from each far-leg pose to the corner
    np.testing.assert_allclose(est[:corner, :2], est_corner - behind(k_far, -b * 8.0), atol=1e-9)
    # Every heading is off by b times the distance still to travel.
    remaining = np.concatenate([np.arange(corner, 0, -1) * step + 8.0, k_near * step])
    np.testing.assert_allclose(wrap_rad(est[:, 2] - route[:, 2]), -b * remaining, atol=1e-9)


def test_covariance_of_a_straight_route_by_hand() -> None:
    """N = 40 steps of t = 0.5 m along +x from the PVP (pose 0) to the end (x = 20 m)."""
    n, t = 40, 0.5
    route = along(np.column_stack([np.arange(n + 1) * t, np.zeros(n + 1)]))
    # Translation noise only: the PVP slides along x, variance N·alpha3·t².
    cov = pvp_covariance(route, 0, OdometryConfig(alpha1=0, alpha2=0, alpha3=0.01, alpha4=0, heading_bias_sd_rad_per_m=0))
    np.testing.assert_allclose(cov, np.diag([n * 0.01 * t**2, 0.0, 0.0]), atol=1e-15)
    # Bias only: an arc of curvature b; its start lies b·L²/2 to the side and is turned by b·L.
    sd, length = 0.003, n * t
    cov = pvp_covariance(route, 0, OdometryConfig(alpha1=0, alpha2=0, alpha3=0, alpha4=0, heading_bias_sd_rad_per_m=sd))
    column = np.array([0.0, length**2 / 2, -length])
    np.testing.assert_allclose(cov, sd**2 * np.outer(column, column), atol=1e-15)
    # Turn noise from translation: step i's two turns (each alpha2·t²) swing the PVP about x = i·t
    # and x = (i + 1)·t, so y has variance alpha2·t²·sum(i² + (i+1)²)·t² and yaw 2·N·alpha2·t².
    a2 = 1e-4
    cov = pvp_covariance(route, 0, OdometryConfig(alpha1=0, alpha2=a2, alpha3=0, alpha4=0, heading_bias_sd_rad_per_m=0))
    i = np.arange(n)
    assert cov[1, 1] == pytest.approx(a2 * t**4 * float(np.sum(i**2 + (i + 1) ** 2)))
    assert cov[2, 2] == pytest.approx(2 * n * a2 * t**2)
    assert cov[1, 2] == pytest.approx(-a2 * t**3 * float(np.sum(2 * i + 1)))
    assert cov[0, 0] == 0.0 and cov[0, 1] == 0.0
    # Only the steps after the PVP count; at the end there is nothing left.
    assert np.array_equal(pvp_covariance(route, n, OdometryConfig()), np.zeros((3, 3)))
    assert pvp_covariance(route, 10, OdometryConfig())[2, 2] < pvp_covariance(route, 0, OdometryConfig())[2, 2]


def test_k_is_the_95_percent_radius() -> None:
    assert radius95_m(np.diag([4.0, 1.0, 0.3])) == pytest.approx(math.sqrt(CHI2_2DOF_95 * 4.0))
    rot = np.array([[math.cos(0.4), -math.sin(0.4)], [math.sin(0.4), math.cos(0.4)]])
    assert radius95_m(rot @ np.diag([1.0, 9.0]) @ rot.T) == pytest.approx(math.sqrt(CHI2_2DOF_95 * 9.0))
    assert radius95_m(np.zeros((3, 3))) == 0.0


def monte_carlo(route: NDArray[np.float64], pvp: int, config: OdometryConfig, samples: int, seed: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(seed)
    err = np.array([sample_estimate(route, config, rng).world_poses[pvp] - route[pvp] for _ in range(samples)])
    err[:, 2] = wrap_rad(err[:, 2])
    return err


DEFAULT = OdometryConfig()
QUIET = OdometryConfig(
    alpha1=DEFAULT.alpha1 / 100, alpha2=DEFAULT.alpha2 / 100, alpha3=DEFAULT.alpha3 / 100, alpha4=DEFAULT.alpha4 / 100,
    heading_bias_sd_rad_per_m=DEFAULT.heading_bias_sd_rad_per_m / 10,
)
"""The default model with every variance a hundredth: small enough for the linearisation to hold in
every entry (with the defaults, the along-track variance of a straight route is mostly the
second-order shortening by the heading error, which the linear Σ leaves out)."""


@pytest.mark.parametrize("shape", ["straight", "curved"])
def test_propagated_covariance_matches_monte_carlo(shape: str) -> None:
    """4000 draws: the PVP's empirical error covariance is the propagated one to within sampling
    error (a variance estimated from 4000 draws has an sd of 2.2%)."""
    s = np.arange(0.0, 40.0 + 1e-9, 0.25)
    xy = np.column_stack([s, np.zeros_like(s)]) if shape == "straight" else np.column_stack([6 * np.sin(s / 6), 6 - 6 * np.cos(s / 6)])
    route = along(xy)
    pvp = 12
    route[pvp, 2] += 1.2  # the PVP looks aside, so the steps around it turn
    # The defaults, as a whole: Σ within 3% (Frobenius), K within 2%, and K holds 95-99% of the
    # errors (0.986 for a thin Gaussian ellipse).
    cov = pvp_covariance(route, pvp, DEFAULT)
    err = monte_carlo(route, pvp, DEFAULT, 4000, seed=11)
    emp = np.cov(err.T)
    assert np.linalg.norm(emp - cov) / np.linalg.norm(cov) < 0.03
    assert abs(radius95_m(emp) / radius95_m(cov) - 1.0) < 0.02
    assert 0.95 <= float(np.mean(np.hypot(err[:, 0], err[:, 1]) <= radius95_m(cov))) <= 0.99
    # Quiet noise, entry by entry, relative to sqrt(Σ_ii·Σ_jj).
    cov = pvp_covariance(route, pvp, QUIET)
    emp = np.cov(monte_carlo(route, pvp, QUIET, 4000, seed=12).T)
    np.testing.assert_array_less(np.abs(emp - cov) / np.sqrt(np.outer(np.diag(cov), np.diag(cov))), 0.07)


def test_config_refuses_negative_or_nan() -> None:
    with pytest.raises(AlconError, match="alpha3"):
        OdometryConfig(alpha3=-1.0)
    with pytest.raises(AlconError, match="heading-bias-sd-rad-per-m"):
        OdometryConfig(heading_bias_sd_rad_per_m=float("nan"))
