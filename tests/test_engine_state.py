"""State in the terms other engines use (issue 10, item 6): an inertial initial state,
mu and R_E as scenario fields."""

import math

import numpy as np
import pandas as pd
import pytest

from aocs_lib.parameters import INERTIAL_STATE
from aocs_lib.physics.environment import exponential_density
from aocs_lib.physics.orbit import MU_EARTH, R_EARTH
from aocs_lib.sim.simulate import _params_frame, build_track, member_inputs, simulate

RELATIVE = pd.DataFrame(
    {
        "dJ11": [0.0, 0.03, -0.02],
        "dphi2_deg": [0.0, 2.0, -4.0],
        "init_alpha_deg": [3.0, 0.0, -1.5],
        "init_gamma_deg": [0.0, 2.0, 0.5],
        "init_wy": [0.0, 1e-3, -5e-4],
    }
)
Q_COLS, W_COLS = list(INERTIAL_STATE)[:4], list(INERTIAL_STATE)[4:]


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(duration_orbits=0.1)


def _as_inertial(scn, rel: pd.DataFrame) -> pd.DataFrame:
    """The same members with their initial state in inertial terms (what member_inputs makes)."""
    mi = member_inputs(scn, _params_frame(rel), build_track(scn))
    out = rel.drop(columns=[c for c in rel if c.startswith("init_")])
    for j, c in enumerate(Q_COLS):
        out[c] = mi.q0[:, j]
    for j, c in enumerate(W_COLS):
        out[c] = mi.w0[:, j]
    return out


def test_inertial_initial_state_reproduces_the_relative_one_bit_for_bit(short):
    rel = simulate(short, RELATIVE, return_final=True)
    inr = simulate(short, _as_inertial(short, RELATIVE), return_final=True)
    for k in ("psi", "psi_alpha", "psi_beta", "psi_gamma", "q_final", "omega_final"):
        np.testing.assert_array_equal(inr[k].values, rel[k].values, err_msg=k)


def test_one_batch_may_mix_forms_across_members_but_not_within_one(short):
    inr = _as_inertial(short, RELATIVE)
    both = pd.concat([RELATIVE.iloc[[0]], inr.iloc[[1, 2]]], ignore_index=True)  # NaN-filled
    whole = simulate(short, both)
    np.testing.assert_array_equal(whole.psi.values, simulate(short, RELATIVE).psi.values)
    mixed = inr.assign(init_wy=[np.nan, 1e-3, np.nan])
    with pytest.raises(ValueError, match=r"member\(s\) \[1\] give the initial state both"):
        simulate(short, mixed)


def test_partial_or_non_unit_inertial_state_is_refused_naming_the_member(short):
    inr = _as_inertial(short, RELATIVE)
    with pytest.raises(ValueError, match=r"member\(s\) \[0, 1, 2\] give only part.*init_omega_z"):
        simulate(short, inr.drop(columns="init_omega_z"))
    bad = inr.copy()
    bad.loc[2, Q_COLS] *= 1.001
    with pytest.raises(ValueError, match=r"member\(s\) \[2\].*unit quaternion.*1.001"):
        simulate(short, bad)
    bad = inr.copy()
    bad.loc[1, "init_omega_x"] = np.inf
    with pytest.raises(ValueError, match=r"member\(s\) \[1\]"):
        simulate(short, bad)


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
