"""State in the terms other engines use (issue 10, item 6): an inertial initial state,
the inertial quaternion and absolute rate as time series, UTC times, mu and R_E as
scenario fields."""

import math

import numpy as np
import pandas as pd
import pytest
from conftest import KERNEL_RTOL

from aocs_lib.parameters import INERTIAL_STATE
from aocs_lib.physics.environment import exponential_density
from aocs_lib.physics.orbit import MU_EARTH, R_EARTH
from aocs_lib.physics.rotations import angles_231, dcm_from_quat
from aocs_lib.sim.simulate import (
    DEFAULT_TIMESERIES,
    _params_frame,
    build_track,
    member_inputs,
    simulate,
)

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


def test_quaternion_and_absolute_rate_series_are_the_state(short):
    """At every recorded step: angles = angles_231(A(q) A_RI^T), omega_rel = omega - D w_R
    (docs/conventions.md §1-2), and the first sample is the given inertial state."""
    inr = _as_inertial(short, RELATIVE)
    ds = simulate(short, inr, timeseries=60.0, timeseries_vars="all")
    q, w = ds.quaternion.values, ds.omega.values
    assert ds.quaternion.dims == ("member", "time", "quat")
    assert list(ds.quat.values) == ["q0", "q1", "q2", "q3"]
    np.testing.assert_array_equal(q[:, 0], inr[Q_COLS].to_numpy())
    np.testing.assert_array_equal(w[:, 0], inr[W_COLS].to_numpy())
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, rtol=0, atol=1e-14)
    track = build_track(short)
    k = np.rint(2 * ds.time.values / short.step_s).astype(int)  # half-step index
    D = dcm_from_quat(q) @ np.swapaxes(track.A_RI[k], -1, -2)
    np.testing.assert_allclose(
        np.degrees(np.stack(angles_231(D), axis=-1)), ds.angles.values, rtol=0, atol=1e-12
    )
    w_rel = w - np.einsum("mtij,tj->mti", D, track.w_R[k])
    np.testing.assert_allclose(w_rel, ds.omega_rel.values, rtol=0, atol=1e-17)


def test_default_series_are_todays_and_unknown_ones_are_refused(short):
    ds = simulate(short, None, timeseries=60.0)
    assert [v for v in ds.data_vars if "time" in ds[v].dims] == list(DEFAULT_TIMESERIES)
    one = simulate(short, None, timeseries=60.0, timeseries_vars=("omega",))
    assert [v for v in one.data_vars if "time" in one[v].dims] == ["omega"]
    with pytest.raises(ValueError, match="unknown time series"):
        simulate(short, None, timeseries=60.0, timeseries_vars=("q",))


def test_time_axis_has_seconds_since_epoch_and_utc(short):
    ds = simulate(short, None, timeseries=60.0)
    assert ds.time.attrs["units"] == "s"
    assert ds.utc.dims == ("time",) and ds.utc.dtype == "datetime64[ns]"
    assert ds.utc.values[0] == np.datetime64("2024-01-01T00:00:00")
    seconds = (ds.utc.values - ds.utc.values[0]) / np.timedelta64(1, "s")
    np.testing.assert_array_equal(seconds, ds.time.values)
    later = simulate(short.replace(epoch="2024-03-05T06:07:08Z"), None, timeseries=60.0)
    assert later.utc.values[1] == np.datetime64("2024-03-05T06:08:08")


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
    np.testing.assert_allclose(track.rho, want, rtol=KERNEL_RTOL)  # NumPy's exp: a libm
