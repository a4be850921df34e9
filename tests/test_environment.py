"""Geomagnetic field, Earth rotation and Sun against ppigrf, skyfield and almanac values."""

import numpy as np
import pytest
from skyfield.framelib import itrs

from aocs_lib.physics import environment as env
from aocs_lib.physics.orbit import R_EARTH, circular_orbit_state

EPOCH = "2024-01-01T00:00:00Z"


def _orbit(n=200):
    t = np.linspace(0, 6000, n)
    r, _ = circular_orbit_state(t, R_EARTH + 545.7635e3, np.radians(97.7125), np.radians(141.5575))
    return t, r


def test_earth_rotation_matches_skyfield_itrs():
    t = np.array([0.0, 1234.5, 3599.0, 3601.0, 20000.0, 34000.0])
    A = env.eci_to_ecef(EPOCH, t)
    R = np.moveaxis(itrs.rotation_at(env.skyfield_times(EPOCH, t)), -1, 0)
    np.testing.assert_allclose(A, R, atol=5e-8)


def test_dipole_is_igrf_degree_one():
    t, r = _orbit()
    A = env.eci_to_ecef(EPOCH, t)
    Bd = env.dipole_field_eci(r, A, env.dipole_coefficients(EPOCH))
    B1 = env.igrf_field_eci(r, A, EPOCH, max_degree=1)
    np.testing.assert_allclose(Bd, B1, rtol=1e-10, atol=1e-15)


def test_igrf14_dipole_coefficient_2024():
    g10, g11, h11 = env.dipole_coefficients(EPOCH)
    # IGRF-14 (2025.0: g10 = -29350.0 nT, 2020.0: -29404.8 nT) interpolated to 2024.0
    assert -29380e-9 < g10 < -29350e-9
    assert -1500e-9 < g11 < -1400e-9
    assert 4500e-9 < h11 < 4700e-9


def test_igrf_field_strength_at_546_km():
    t, r = _orbit()
    B = np.linalg.norm(env.igrf_field_eci(r, env.eci_to_ecef(EPOCH, t), EPOCH), axis=1)
    assert 15e-6 < B.min() and B.max() < 55e-6  # LEO at ~550 km: 18-50 uT


@pytest.mark.parametrize("days", [0.0, 80.25, 200.5, 310.0])
def test_sun_direction_matches_almanac_low_precision_formula(days):
    """Astronomical Almanac low-precision Sun (0.01 deg), precessed to J2000."""
    s = env.sun_direction_eci(EPOCH, [days * 86400.0])[0]
    n = 2460310.5 + days - 2451545.0  # JD(2024-01-01 0h UT) - J2000
    L = 280.460 + 0.9856474 * n
    g = np.radians(357.528 + 0.9856003 * n)
    lam = L + 1.915 * np.sin(g) + 0.020 * np.sin(2 * g)  # mean equinox of date
    lam = np.radians(lam - 1.3969713 * n / 36525.0)  # general precession back to J2000
    eps = np.radians(23.4392911)
    ref = np.array([np.cos(lam), np.cos(eps) * np.sin(lam), np.sin(eps) * np.sin(lam)])
    assert np.degrees(np.arccos(np.clip(s @ ref, -1, 1))) < 0.02


def test_exponential_density_scale_height():
    rho = env.exponential_density([500e3, 565e3], 4.3e-13, 500e3, 65e3)
    np.testing.assert_allclose(rho, [4.3e-13, 4.3e-13 / np.e])
