"""State in the terms other engines use (issue 10, item 6): mu and R_E as scenario
fields."""

import math

import numpy as np
import pytest

from aocs_lib.physics.environment import exponential_density
from aocs_lib.physics.orbit import MU_EARTH, R_EARTH
from aocs_lib.sim.simulate import build_track, simulate


def test_mu_and_earth_radius_default_to_wgs84_and_are_validated(paper):
    assert paper.mu_m3_s2 == MU_EARTH and paper.earth_radius_m == R_EARTH
    for k in ("mu_m3_s2", "earth_radius_m"):
        for v in (0.0, -1.0, math.inf, math.nan):
            with pytest.raises(ValueError, match=k):
                paper.replace(**{k: v})


def test_mu_sets_the_orbit_and_the_gravity_gradient_libration(paper):
    """Pitch libration period T_orb / sqrt(3 (J1 - J3) / J2) (linear theory) holds for
    another mu too: the orbit and the kernel's gravity gradient both use the field."""
    scn = paper.replace(
        mu_m3_s2=1.2 * MU_EARTH, actuator="none", aerodynamic=False, random_torque=False,
        residual_dipole=False, j2=False, reference="zero", duration_orbits=3.0, step_s=2.0,
    )
    assert scn.orbital_rate == math.sqrt(1.2 * MU_EARTH / scn.radius_m**3)
    ds = simulate(scn, {"init_alpha_deg": [0.5]}, timeseries=2.0)
    a, t = ds.angles.sel(angle="alpha").values[0], ds.time.values
    up = np.where((a[:-1] < 0) & (a[1:] >= 0))[0]
    period = np.mean(np.diff(t[up] - a[up] * (t[up + 1] - t[up]) / (a[up + 1] - a[up])))
    theory = scn.orbital_period_s / np.sqrt(3 * (0.14 - 0.09) / 0.125)
    assert abs(period / theory - 1) < 0.01
    assert abs(scn.orbital_period_s / paper.orbital_period_s - 1 / math.sqrt(1.2)) < 1e-12


def test_earth_radius_sets_the_orbit_radius_and_the_altitude_of_the_density(paper):
    scn = paper.replace(earth_radius_m=6371e3, density_model="exponential",
                        duration_orbits=0.05)
    assert scn.radius_m == 6371e3 + 1e3 * scn.altitude_km
    track = build_track(scn)
    np.testing.assert_allclose(np.linalg.norm(track.r[0]), scn.radius_m, rtol=1e-12)
    alt = np.linalg.norm(track.r, axis=-1) - 6371e3
    want = exponential_density(alt, scn.density_kg_m3, 1e3 * scn.altitude_km,
                               1e3 * scn.scale_height_km)
    np.testing.assert_array_equal(track.rho, want)
