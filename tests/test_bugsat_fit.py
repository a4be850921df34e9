"""Fits: Gauss-Newton covariance vs brute force, P2's formulas, recovery of the synthetic truth.

Authorities: a Monte Carlo of refits (brute force) for the covariance; the
chord-angle identity for P2 eq. (1.4); the free symmetric top (regular precession,
Landau & Lifshitz §33) for the precession rates; the documented synthetic truth
(data/bugsat1/bugsat1_synthetic_truth.nc) for recovery.
"""

import dataclasses
import datetime as dt
import types

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import least_squares

from aocs_lib.io import data_path
from aocs_lib.papers import p2
from aocs_lib.physics.rotations import dcm_232
from aocs_lib.telemetry import fit as F
from aocs_lib.telemetry import reconstruct
from aocs_lib.telemetry.fit import CHI2_2_999
from aocs_lib.telemetry.models import constant_omega_attitude, reference_euler_motion
from aocs_lib.telemetry.precession import (
    cone_fit,
    precession_rate_p2_definition,
    precession_rate_regular,
)
from aocs_lib.telemetry.synthetic import _perturb_direction, compare_with_truth, truth_state_at

P2_INTERVALS = p2.INTERVALS

FRAMES = str(data_path("bugsat1", "bugsat1_synthetic_frames.json"))
TLES = str(data_path("bugsat1", "bugsat1_synthetic_tle.txt"))
TRUTH = str(data_path("bugsat1", "bugsat1_synthetic_truth.nc"))


def _toy_problem(n=60, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 3000, n))
    s = np.array([0.4, -0.3, 0.866])
    sun_I = np.tile(s / np.linalg.norm(s), (n, 1))
    data = types.SimpleNamespace(
        t=t, sun_I=sun_I, sun_meas=sun_I, A_O2I=np.tile(dcm_232(0.2, 0.3, 0.1), (n, 1, 1))
    )
    return F.problem("free", data)


def test_gauss_newton_covariance_matches_monte_carlo_refits():
    prob = _toy_problem()
    x_true = np.array([0.1, 1.9, -0.05, 70.0, 40.0])
    S0 = F.predict(prob, x_true)[0]
    noise = np.radians(1.0)
    rng = np.random.default_rng(1)
    est, s2_ours, s2_p2 = [], [], []
    for _ in range(300):
        p = dataclasses.replace(prob, sun_meas=_perturb_direction(S0, noise, rng))
        ls = least_squares(
            lambda z, p=p: F.residuals(p, z)[0],
            x_true,
            jac=lambda z, p=p: F._fd_jacobian(p, z),
            method="lm",
        )
        est.append(ls.x)
        J = float(np.sum(ls.fun**2))
        s2_ours.append(J / (2 * p.n - 5))
        s2_p2.append(J / (3 * p.n - 5))
    G = F._fd_jacobian(prob, x_true)
    J_mean = np.mean(s2_ours) * (2 * prob.n - 5)
    sig = np.sqrt(np.diag(F.gauss_newton_covariance(G, J_mean, prob.n)))
    sd = np.std(est, axis=0, ddof=1)
    np.testing.assert_allclose(sd / sig, 1.0, atol=0.15)
    # s^2 = J/(2N - p) is unbiased for the per-axis noise; P2's 3N - 5 is 2/3 of it
    assert np.mean(s2_ours) / noise**2 == pytest.approx(1.0, abs=0.05)
    assert np.mean(s2_p2) / noise**2 == pytest.approx(2 / 3, abs=0.05)


def test_p2_sigma_J_and_delta_S_formulas():
    # delta_S is the angle whose chord is sigma_J: two unit vectors 5 deg apart
    a = np.radians(5.0)
    chord = np.linalg.norm(np.array([1, 0, 0]) - np.array([np.cos(a), np.sin(a), 0]))
    assert F.delta_S(chord) == pytest.approx(5.0, rel=1e-9)
    assert F.sigma_J(0.12**2 * (3 * 113 - 5), 113) == pytest.approx(0.12)
    assert F.delta_S(0.11) == pytest.approx(6.3, abs=0.05)  # P2 table 3, row 1


def test_precession_rates_of_a_free_symmetric_top_and_of_a_rigid_rotation():
    # Ix = Iz = 1, Iy = 1.3 (mu = 0.3): Y circles K at |K|/Ix, the body rate is |omega|
    omega = np.radians([0.15, 2.0, -0.1])
    t = np.linspace(0.0, 2000.0, 801)
    A, w = reference_euler_motion(omega, np.array([1.0, 1.3, 1.0]), np.eye(3), t)
    K, alpha_k, rate = cone_fit(A[:, 1, :], t)
    wn = np.hypot(omega[0], omega[2])
    assert rate == pytest.approx(precession_rate_regular(wn, omega[1], 0.3), rel=1e-6)
    assert alpha_k == pytest.approx(np.arctan(wn / (1.3 * omega[1])), rel=1e-6)
    assert rate == pytest.approx(wn / np.sin(alpha_k), rel=1e-6)  # P2 fig. 12
    np.testing.assert_allclose(precession_rate_p2_definition(w), np.linalg.norm(omega))
    assert rate / np.linalg.norm(omega) == pytest.approx(1.3, abs=0.01)
    # P2's constant-omega model: Y circles omega, and the rate is |omega| exactly
    A = constant_omega_attitude(omega[None], np.eye(3)[None], t)[0]
    K, alpha_k, rate = cone_fit(A[:, 1, :], t)
    assert rate == pytest.approx(precession_rate_p2_definition(omega), rel=1e-9)
    assert alpha_k == pytest.approx(np.arctan(wn / omega[1]), rel=1e-9)


def _true_rates(ds, truth, i):
    """The truth's rate of body Y about H and mean |omega| on interval i's grid [deg/s]."""
    k = int(np.argmin(np.abs(truth["start"].values - ds["start"].values[i])))
    t0 = ds["t0"].values[i].astype("datetime64[us]").astype(dt.datetime)
    t = ds["dense_t"].values[i]
    when = [t0.replace(tzinfo=dt.timezone.utc) + dt.timedelta(seconds=float(x)) for x in t]
    A, w = truth_state_at(truth, k, when)
    h = A[0].T @ (truth["inertia"].values[k] * w[0])
    h /= np.linalg.norm(h)
    e1 = np.cross(h, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    y = A[:, 1, :]
    az = np.unwrap(np.arctan2(y @ np.cross(h, e1), y @ e1))
    rate = np.polyfit(t, az, 1)[0]
    return np.degrees(rate), np.degrees(precession_rate_p2_definition(w).mean())


def _assert_rates_match_truth(ds, truth, i, n_sigma=3.0):
    ours, p2_way = _true_rates(ds, truth, i)
    for name, true in (("precession_rate", ours), ("precession_rate_p2_definition", p2_way)):
        err = float(ds[name].values[i]) - true
        sigma = float(ds[f"{name}_sigma"].values[i])
        assert abs(err) < n_sigma * sigma, (i, name, err, sigma)


def test_p2_form_is_detected_unreachable_on_interval_3_and_fine_on_interval_5():
    ivs = [(P2_INTERVALS[2][0], P2_INTERVALS[2][1]), (P2_INTERVALS[4][0], P2_INTERVALS[4][1])]
    ds = reconstruct(FRAMES, TLES, ivs, model="constant_omega", profile="quick", seed=0)
    truth = xr.open_dataset(TRUTH)
    assert bool(truth.p2_reachable[2]) is False and bool(truth.p2_reachable[4]) is True
    assert list(ds.alpha_range_ok.values) == [False, True]
    assert ds.delta_J_sigma2.values[0] > CHI2_2_999 > ds.delta_J_sigma2.values[1]
    # constant-omega returns the interval-mean rate, not omega(t0)
    rows = compare_with_truth(ds, truth)
    assert np.abs(rows[1]["omega_err_vs_mean"]).max() < 0.03
    # under constant omega the rate of Y about its cone axis is P2's |omega|
    np.testing.assert_allclose(ds.precession_rate, ds.precession_rate_p2_definition, rtol=1e-9)
    np.testing.assert_allclose(ds.precession_rate_p2_definition, ds.omega_norm, rtol=1e-12)
    assert rows[1]["sun_body_err_deg"] < 3.0
    for name, var in ds.data_vars.items():
        if not np.issubdtype(var.dtype, np.datetime64):
            assert "units" in var.attrs and "long_name" in var.attrs, name
    for key in ("package_version", "git_revision", "seed", "created", "data_source"):
        assert key in ds.attrs
    assert ds.attrs["data_source"] == "synthetic"


def test_euler_fit_recovers_truth_on_interval_2():
    iv = [(P2_INTERVALS[1][0], P2_INTERVALS[1][1])]
    ds = reconstruct(FRAMES, TLES, iv, model="euler", profile="quick", seed=0)
    truth = xr.open_dataset(TRUTH)
    row = compare_with_truth(ds, truth)[0]
    assert np.all(np.abs(row["omega_z"]) < 3) and np.all(np.abs(row["omega_err"]) < 0.05)
    assert abs(row["mu_err"]) < 0.02
    assert ds.delta_S.values[0] < 1.2 < ds.delta_S_sun_gauge.values[0]
    assert row["attitude_err_full_deg"] < 2.0  # magnetometer fixes the spin angle
    # both precession rates, ours (Y about H) and P2's (|omega|), within 3 sigma of the truth
    _assert_rates_match_truth(ds, truth, 0)
    assert float(ds.precession_rate[0] / ds.precession_rate_p2_definition[0]) > 1.25


@pytest.mark.slow
def test_euler_recovers_all_five_intervals_and_joint_mu():
    ds = reconstruct(FRAMES, TLES, p2.intervals(), model="euler", profile="paper", joint=True)
    truth = xr.open_dataset(TRUTH)
    rows = compare_with_truth(ds, truth)
    for i, r in enumerate(rows):
        assert np.all(np.abs(r["omega_z"]) < 3) and np.all(np.abs(r["omega_err"]) < 0.05), r
        assert r["attitude_err_full_deg"] < 3.0
        _assert_rates_match_truth(ds, truth, i)
    assert abs(float(ds.mu_joint) - 0.30) < 0.02
    assert sum(abs(r["mu_err"]) < 0.02 for r in rows) >= 4


def test_reconstruct_takes_read_objects_and_datetime_intervals():
    import datetime as dt

    from aocs_lib.telemetry.frames import read_frames
    from aocs_lib.telemetry.tle import read_tles

    start = dt.datetime(2022, 5, 15, 8, 41, tzinfo=dt.timezone.utc)
    ds = reconstruct(read_frames(FRAMES), read_tles(TLES), [(start, 6420)], profile="quick")
    assert ds.sizes["interval"] == 1 and int(ds.n_vectors[0]) == 117
    assert "p2_omega" not in ds  # the library attaches no paper's values
    with pytest.raises(ValueError, match="no time zone"):
        reconstruct(FRAMES, TLES, [(dt.datetime(2022, 5, 15), 6420)])
    with pytest.raises(ValueError, match=r"intervals = None; give \[\(start_utc, duration_s\)"):
        reconstruct(FRAMES, TLES, None)
