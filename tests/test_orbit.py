"""Orbits and orbital frames against two-body theory and J2 secular theory."""

import numpy as np

from aocs_lib.physics.orbit import (
    J2_EARTH,
    MU_EARTH,
    R_EARTH,
    circular_orbit_state,
    frame_o1,
    frame_o2,
    j2_acceleration,
    kepler_j2_state,
    omega_o1,
    orbital_rate,
)
from aocs_lib.physics.rotations import orthonormality_error

A = R_EARTH + 545.7635e3
INC, RAAN = np.radians(97.7125), np.radians(141.5575)


def test_circular_orbit_is_circular_with_kepler_period():
    n = orbital_rate(A)
    t = np.linspace(0, 2 * np.pi / n, 50)
    r, v = circular_orbit_state(t, A, INC, RAAN)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), A, rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), np.sqrt(MU_EARTH / A), rtol=1e-14)
    np.testing.assert_allclose(r[-1], r[0], atol=1e-6 * A)
    h = np.cross(r[0], v[0])
    np.testing.assert_allclose(np.degrees(np.arccos(h[2] / np.linalg.norm(h))), 97.7125)


def test_o1_angular_velocity_of_kepler_circle_is_orbital_rate_about_x2():
    t = np.linspace(0, 6000, 13)
    r, v = circular_orbit_state(t, A, INC, RAAN)
    a = -MU_EARTH * r / A**3
    w = omega_o1(r, v, a)
    np.testing.assert_allclose(w, np.tile([0, orbital_rate(A), 0], (13, 1)), atol=1e-15)


def test_o1_axes_and_their_rate_match_finite_differences_on_j2_orbit():
    eps = 1.5 * J2_EARTH * MU_EARTH * R_EARTH**2
    t = np.arange(0, 600.0, 0.5)
    r0, v0 = circular_orbit_state([0.0], A, INC, RAAN)
    r, v, a = kepler_j2_state(t, r0[0], v0[0], eps)
    O = frame_o1(r, v)
    assert orthonormality_error(O).max() < 1e-14
    assert np.all(np.einsum("ni,ni->n", O[:, 0], v) > 0.99 * np.linalg.norm(v, axis=1))
    # [w]x = -A' A^T for A' = -[w]x A
    dO = np.gradient(O, t, axis=0, edge_order=2)
    W = -dO @ np.swapaxes(O, 1, 2)
    w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    w = omega_o1(r, v, a)
    np.testing.assert_allclose(w_fd[5:-5], w[5:-5], atol=1e-10)
    assert np.abs(w[:, 2]).max() > 1e-9  # J2 makes the out-of-plane rate non-zero


def test_j2_nodal_regression_matches_secular_theory():
    eps = 1.5 * J2_EARTH * MU_EARTH * R_EARTH**2
    np.testing.assert_allclose(eps, 2.63326922072e25, rtol=1e-4)  # P1 table 2
    n = orbital_rate(A)
    t = np.linspace(0, 86400.0, 3)
    r0, v0 = circular_orbit_state([0.0], A, INC, RAAN)
    r, v, _ = kepler_j2_state(t, r0[0], v0[0], eps)
    h = np.cross(r, v)
    raan = np.arctan2(h[:, 0], -h[:, 1])
    rate = (raan[-1] - raan[0]) / t[-1]
    theory = -1.5 * n * J2_EARTH * (R_EARTH / A) ** 2 * np.cos(INC)
    # sun-synchronous orbit: about +0.9856 deg/day
    np.testing.assert_allclose(rate, theory, rtol=0.02)
    np.testing.assert_allclose(np.degrees(rate) * 86400, 0.9856, rtol=0.03)


def test_j2_acceleration_is_minus_gradient_of_potential():
    eps = 2.63326922072e25
    r = np.array([4.1e6, -3.3e6, 4.2e6])

    def U(x):  # J2 potential energy per unit mass, U = eps/(3 r^3) (3 z^2/r^2 - 1)
        rn = np.linalg.norm(x)
        return eps / (3 * rn**3) * (3 * x[2] ** 2 / rn**2 - 1)

    g = np.array([(U(r + d) - U(r - d)) / 2.0 for d in np.eye(3) * 1.0])
    np.testing.assert_allclose(j2_acceleration(r, eps), -g, rtol=1e-6)


def test_o2_frame_axes():
    r, v = circular_orbit_state([0.0, 100.0], A, INC, RAAN)
    O2 = frame_o2(r, v)
    assert orthonormality_error(O2).max() < 1e-14
    np.testing.assert_allclose(O2[:, 0], r / A, atol=1e-15)
    np.testing.assert_allclose(O2[:, 1], v / np.linalg.norm(v, axis=1)[:, None], atol=1e-12)


def test_sgp4_matches_vallado_verification_case_00005():
    """Vallado et al. (2006) SGP4 verification, satellite 00005 at t_since = 0 (TEME).

    skyfield returns GCRS; in mid-2000 TEME and GCRS differ by < 0.02 deg
    (precession since J2000 plus nutation), lengths are frame-free.
    """
    import datetime as dt

    from aocs_lib.physics.orbit import sgp4_state

    lines = (
        "1 00005U 58002B   00179.78495062  .00000023  00000-0  28098-4 0  4753",
        "2 00005  34.2682 348.7242 1859667 331.7664  19.3264 10.82419157413667",
    )
    epoch = dt.datetime(2000, 1, 1, tzinfo=dt.UTC) + dt.timedelta(days=179.78495062 - 1)
    r, v = sgp4_state(lines, [epoch])
    r_teme = np.array([7022.46529266, -1400.08296755, 0.03995155]) * 1e3
    v_teme = np.array([1.893841015, 6.405893759, 4.534807250]) * 1e3
    np.testing.assert_allclose(np.linalg.norm(r[0]), np.linalg.norm(r_teme), atol=1.0)
    np.testing.assert_allclose(np.linalg.norm(v[0]), np.linalg.norm(v_teme), atol=1e-3)
    ang = np.degrees(np.arccos(r[0] @ r_teme / np.linalg.norm(r[0]) / np.linalg.norm(r_teme)))
    assert ang < 0.02
