"""One call for the whole BugSat-1 study: :func:`reconstruct` (SPEC §6, P2 tables 3-4).

For every interval:

1. Sun vectors of the interval, the TLE at or before its start, SGP4, DE421 Sun, O2;
2. the constant-omega model in the **Sun gauge** (every observable attitude
   representable) - the reference for the checks below and the start of (3);
3. ``model="constant_omega"``: P2's fit itself, ``b = (omega, psi, alpha)``
   with ``phi(t0) = 0`` inside P2 table 2's bounds.  If its J exceeds the
   Sun-gauge J by more than the chi-square(2) 99.9 % point (13.8 s^2), no
   ``phi = 0`` solution with alpha in [0, 90 deg] represents the data:
   ``alpha_range_ok`` is False and the P2 numbers must not be read as a fit;
   ``model="euler"``: the torque-free Euler model with inertia ratios, DE
   inside bounds around (2) (rates +-0.6 deg/s, Sun angles +-15/30 deg),
   then polished;
4. uncertainty (Gauss-Newton), precession analysis (table 4), and the
   magnetometer against IGRF-14 to fix the rotation about the Sun line.

``joint_fit`` refits all intervals' Euler parameters with shared inertia
ratios.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np
import xarray as xr

from aocs_lib.io import data_path, provenance
from aocs_lib.papers import p2
from aocs_lib.physics.environment import eci_to_ecef, igrf_field_eci
from aocs_lib.physics.rotations import angles_232
from aocs_lib.telemetry import fit as F
from aocs_lib.telemetry.attitude import angle_between_dcms, sun_line_rotation, triad
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.geometry import geometry
from aocs_lib.telemetry.intervals import interval_data, parse_intervals
from aocs_lib.telemetry.models import constant_omega_attitude, euler_attitude, inertia_from_ratios
from aocs_lib.telemetry.precession import precession_constant_omega, precession_euler
from aocs_lib.telemetry.synthetic import P2_INTERVALS, p2_reachable
from aocs_lib.telemetry.tle import read_tles

__all__ = [
    "reconstruct",
    "joint_fit",
    "euler_bounds",
    "PROFILES",
    "p2_reference",
    "CHI2_2_999",
]

#: chi-square with 2 degrees of freedom, 99.9 % point
CHI2_2_999 = 13.8155

#: DE sizes per notebook profile
PROFILES = {
    "paper": {
        "constant": {"popsize": 20, "maxiter": 400, "n_starts": 3},
        "euler": {"popsize": 20, "maxiter": 400, "n_starts": 4},
        "n_mc": 200,
    },
    "quick": {
        "constant": {"popsize": 12, "maxiter": 200, "n_starts": 2},
        "euler": {"popsize": 15, "maxiter": 200, "n_starts": 3},
        "n_mc": 50,
    },
}



def p2_reference():
    """P2's printed tables (``data/reference_values.json`` ["P2"])."""
    return p2.reference()


def euler_bounds(x_free, omega_halfwidth=0.6):
    """Euler-fit bounds around a Sun-gauge constant-omega solution.

    Rates: +-``omega_halfwidth`` deg/s transverse (nutation), +-0.1 deg/s about Y;
    beta +-15 deg, lam +-30 deg; mu in [0.02, 0.8]; kappa = Iz/Ix in [0.8, 1.25].
    """
    x = np.asarray(x_free, float)
    return [
        (x[0] - omega_halfwidth, x[0] + omega_halfwidth),
        (x[1] - 0.1, x[1] + 0.1),
        (x[2] - omega_halfwidth, x[2] + omega_halfwidth),
        (max(0.0, x[3] - 15.0), min(180.0, x[3] + 15.0)),
        (x[4] - 30.0, x[4] + 30.0),
        (0.02, 0.8),
        (0.8, 1.25),
    ]


def _load(frames, tles):
    if isinstance(frames, xr.Dataset):
        telemetry = frames
    else:
        telemetry = read_frames(frames)
    if isinstance(tles, (str, os.PathLike)):
        tles = read_tles(tles)
    return telemetry, list(tles)


def _sun_body_t0(prob, x):
    return F.predict(prob, x, t=np.zeros(1), sun_I=prob.sun_I[:1])[0, 0]


def _p2_angles(prob, x, cov, n_mc, rng):
    """phi = 0 encoding (psi, alpha) of a fit's S_B(t0): value, sigma (MC), in-range flag."""
    sun_O2 = prob.A_O2I0 @ prob.sun_I[0]

    def enc(xx):
        ok, sols = p2_reachable(sun_O2, _sun_body_t0(prob, xx))
        if not sols:
            return False, np.nan, np.nan
        inside = [s for s in sols if 0 <= s[1] <= np.pi / 2]
        psi, alpha = (inside or sorted(sols, key=lambda s: abs(s[1] - np.pi / 4)))[0]
        return ok, np.degrees(psi), np.degrees(alpha)

    ok, psi, alpha = enc(x)
    draws = rng.multivariate_normal(x, cov, size=n_mc, method="eigh") if n_mc else []
    vals = np.array([enc(d)[1:] for d in draws]) if len(draws) else np.empty((0, 2))
    dpsi = np.degrees(np.angle(np.exp(1j * np.radians(vals[:, 0] - psi)))) if len(vals) else []
    finite = np.isfinite(vals[:, 1]) if len(vals) else np.zeros(0, bool)
    s_psi = float(np.std(np.asarray(dpsi)[finite])) if finite.sum() > 1 else np.nan
    s_alpha = float(np.std(vals[finite, 1])) if finite.sum() > 1 else np.nan
    return bool(ok), psi, alpha, s_psi, s_alpha


def _attitude_series(prob, x, t):
    """``A_BI`` (N, 3, 3) of a fitted model at times t since t0."""
    X = np.atleast_2d(x)
    A0 = F.initial_attitude(prob, X)
    if prob.kind == "euler":
        A, _ = euler_attitude(
            np.radians(X[:, :3]), inertia_from_ratios(X[:, 5], X[:, 6]), A0, t, prob.step_s
        )
        return A[0]
    return constant_omega_attitude(np.radians(X[:, :3]), A0, t)[0]


def _magnetometer(data, prob, x):
    """Resolve the Sun-line rotation with the magnetometer; TRIAD per beacon."""
    tel = data.telemetry
    t_all = (
        tel["time"].values - np.datetime64(data.t0.replace(tzinfo=None), "ns")
    ) / np.timedelta64(1, "s")
    use = (
        (t_all >= 0) & tel["sun_valid"].values & np.all(np.isfinite(tel["mag_body"].values), axis=1)
    )
    if use.sum() < 3:
        return None
    t = t_all[use]
    geo = geometry(data.tle.lines, data.t0, t)
    B_I = igrf_field_eci(geo.r, eci_to_ecef(data.t0, t), data.t0)
    b = tel["mag_body"].values[use]
    A_fit = _attitude_series(prob, x, t)
    chi, rms = sun_line_rotation(A_fit, b, B_I, geo.sun_I[0])
    from aocs_lib.telemetry.attitude import rotation_about

    R = rotation_about(geo.sun_I[0], chi)
    A_full_t0 = _attitude_series(prob, x, np.zeros(1))[0] @ R
    A_BO2 = A_full_t0 @ data.A_O2I[0].T
    psi, alpha, phi = (float(np.degrees(a)) for a in angles_232(A_BO2))
    s_meas = tel["sun_body"].values[use]
    A_triad = triad(s_meas, b, geo.sun_I, B_I)
    A_model = A_fit @ R
    err = np.degrees(angle_between_dcms(A_triad, A_model))
    return {
        "chi_deg": float(np.degrees(chi)),
        "mag_rms_deg": float(np.degrees(rms)),
        "psi_full": psi % 360.0,
        "alpha_full": alpha,
        "phi_full": phi % 360.0,
        "A_BI_t0": A_full_t0,
        "triad_vs_model_median_deg": float(np.median(err)),
        "n_mag": int(use.sum()),
    }


def _dense(data, n=600):
    t = np.linspace(0.0, float(data.t[-1]), n)
    return geometry(data.tle.lines, data.t0, t)


def _gyro_at_t0(data, max_dt_s=60.0):
    """Fine-gyro rate [deg/s] of the beacon nearest t0, if within ``max_dt_s``."""
    tel = data.telemetry
    if "fine_gyro" not in tel or tel.sizes["time"] == 0:
        return None
    dt = np.abs(
        (tel["time"].values - np.datetime64(data.t0.replace(tzinfo=None), "ns"))
        / np.timedelta64(1, "s")
    )
    i = int(np.argmin(dt))
    g = tel["fine_gyro"].values[i]
    if dt[i] > max_dt_s or not np.all(np.isfinite(g)) or np.linalg.norm(g) > 10:
        return None
    return g


def _fit_interval(data, model, seed, sizes, n_mc):
    out = {"data": data}
    free = F.fit(F.problem("free", data), seed=seed, **sizes["constant"])
    out["free"] = free
    prob_free = F.problem("free", data)
    if model == "constant_omega":
        prob = F.problem("p2", data)
        res = F.fit(prob, seed=seed, **sizes["constant"])
        s2 = free.J / (2 * data.n - 5)
        out["delta_J_sigma2"] = (res.J - free.J) / s2
        out["alpha_range_ok"] = bool(out["delta_J_sigma2"] < CHI2_2_999)
        out["psi_alpha"] = (
            float(res.x[3]),
            float(res.x[4]),
            float(res.sigma[3]),
            float(res.sigma[4]),
        )
    elif model == "euler":
        prob = F.problem("euler", data, bounds=euler_bounds(free.x))
        x0 = np.r_[free.x, 0.3, 1.0]
        extra = [x0]
        g = _gyro_at_t0(data)
        if g is not None:  # P2 §2: rate ranges "from the gyro telemetry"; here only a start
            extra.append(np.r_[g, free.x[3:], 0.3, 1.0])
        res = F.fit(prob, seed=seed, x0=x0, extra_starts=extra, **sizes["euler"])
        ok, psi, alpha, s_psi, s_alpha = _p2_angles(
            prob, res.x, res.cov, n_mc, np.random.default_rng(seed)
        )
        out["alpha_range_ok"] = ok
        out["psi_alpha"] = (psi, alpha, s_psi, s_alpha)
        out["delta_J_sigma2"] = np.nan
    else:
        raise ValueError(f"model {model!r} unknown; expected 'constant_omega' or 'euler'")
    out["prob"], out["res"] = prob, res
    out["prob_free"] = prob_free
    dense = _dense(data)
    out["dense"] = dense
    if model == "euler":
        out["prec"] = precession_euler(prob, res.x, res.cov, dense, n_mc, seed)
    else:
        out["prec"] = precession_constant_omega(prob, res.x, res.cov, dense, n_mc, seed)
    out["mag"] = _magnetometer(data, prob, res.x)
    out["sun_model"] = F.predict(prob, res.x)[0]
    out["rms_angle"] = F.rms_angle_deg(prob, res.x)
    return out


def reconstruct(
    frames,
    tles,
    intervals=None,
    *,
    model="constant_omega",
    seed=0,
    profile="paper",
    tle_mode="latest",
    joint=False,
    progress=False,
):
    """Reconstruct BugSat-1's rotation over each interval (P2 tables 3 and 4).

    Parameters
    ----------
    frames : path(s), text, or Dataset from :func:`aocs_lib.bugsat.frames.read_frames`
    tles : path or sequence of :class:`aocs_lib.bugsat.tle.TLE`
    intervals : sequence of (start_utc, duration_s), optional
        ISO strings or datetimes; None means P2 table 1.
    model : {"constant_omega", "euler"}
        P2's constant body rate, or the torque-free Euler model with inertia
        ratios ``mu = (Iy - Iz)/Ix`` and ``kappa = Iz/Ix``.
    seed : int
        Seed of every DE run and Monte Carlo draw.
    profile : {"paper", "quick"} or dict like ``PROFILES["paper"]``
    tle_mode : {"latest", "nearest"}
    joint : bool
        With ``model="euler"``, also fit all intervals with shared inertia
        ratios (``mu_joint``, ``kappa_joint``).

    Returns
    -------
    xarray.Dataset
        Dimension ``interval`` (1-based), ``axis`` (x, y, z): ``omega`` (deg/s,
        at the fit epoch ``t0``; for the constant-omega model its interval
        value), ``psi``, ``alpha`` (deg), ``sigma_J``, ``delta_S`` (deg), their 1-sigma
        errors ``<name>_sigma``; ``alpha_range_ok``; table 4 (``alpha_k``,
        ``precession_rate``, ``epsilon``, ``mu_p2_formula``, ``mu_precession``
        with ``_sigma``); for ``model="euler"`` ``mu``, ``mu_sigma``, ``kappa``;
        magnetometer results (``phi_full`` ...); per-vector residual series and
        dense hodographs for the figures; P2's printed values as ``p2_*``.
    """
    sizes = PROFILES[profile] if isinstance(profile, str) else profile
    telemetry, tle_list = _load(frames, tles)
    ivs = parse_intervals(intervals)
    is_p2 = intervals is None or _same_as_p2(ivs)
    results = []
    iterator = enumerate(ivs)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(list(iterator), desc=f"reconstruct ({model})")
    for k, (start, duration) in iterator:
        data = interval_data(telemetry, tle_list, start, duration, k, tle_mode)
        t_start = time.perf_counter()
        out = _fit_interval(data, model, seed, sizes, sizes["n_mc"])
        out["wall_s"] = time.perf_counter() - t_start
        results.append(out)
    ds = _dataset(results, model, telemetry, seed, is_p2, sizes)
    if joint and model == "euler":
        jf = joint_fit(results)
        ds["mu_joint"] = ((), jf["mu"], _a("1", "inertia ratio (Iy-Iz)/Ix, joint fit"))
        ds["mu_joint_sigma"] = ((), jf["mu_sigma"], _a("1", "1-sigma of mu_joint"))
        ds["kappa_joint"] = ((), jf["kappa"], _a("1", "Iz/Ix, joint fit"))
        ds["kappa_joint_sigma"] = ((), jf["kappa_sigma"], _a("1", "1-sigma of kappa_joint"))
        ds["omega_joint"] = (
            ("interval", "axis"),
            jf["omega"],
            _a("deg/s", "body rate at t0, joint fit"),
        )
        ds["omega_joint_sigma"] = (
            ("interval", "axis"),
            jf["omega_sigma"],
            _a("deg/s", "1-sigma of omega_joint"),
        )
        ds["delta_S_joint"] = ("interval", jf["delta_S"], _a("deg", "delta_S, joint fit"))
        ds.attrs["joint_fit_wall_s"] = jf["wall_s"]
    return ds


def _same_as_p2(ivs):
    ref = parse_intervals(None)
    return len(ivs) == len(ref) and all(
        a[0] == b[0] and abs(a[1] - b[1]) < 1 for a, b in zip(ivs, ref, strict=True)
    )


def _a(units, long_name, **kw):
    return {"units": units, "long_name": long_name, **kw}


def _pad(arrays, width, fill=np.nan):
    out = np.full((len(arrays), width) + np.shape(arrays[0])[1:], fill, dtype=float)
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out


def _dataset(results, model, telemetry, seed, is_p2, sizes):
    n = len(results)
    idx = np.arange(1, n + 1)
    R = [r["res"] for r in results]
    omega = np.array([r.x[:3] for r in R])
    omega_sig = np.array([r.sigma[:3] for r in R])
    pa = np.array([r["psi_alpha"] for r in results], dtype=float)
    prec = [r["prec"] for r in results]

    def pv(key, j):
        return np.array([p[key][j] for p in prec], dtype=float)

    t0 = np.array([np.datetime64(r["data"].t0.replace(tzinfo=None), "ns") for r in results])
    start = np.array([np.datetime64(r["data"].start.replace(tzinfo=None), "ns") for r in results])
    nmax = max(r["data"].n for r in results)
    vt = np.full((n, nmax), np.nan)
    for i, r in enumerate(results):
        vt[i, : r["data"].n] = r["data"].t
    ds = xr.Dataset(
        {
            "duration_s": (
                "interval",
                [r["data"].duration_s for r in results],
                _a("s", "interval length"),
            ),
            "n_vectors": ("interval", [r["data"].n for r in results], _a("1", "valid Sun vectors")),
            "omega": (
                ("interval", "axis"),
                omega,
                _a("deg/s", "body rate at t0 (constant-omega: interval value)"),
            ),
            "omega_sigma": (
                ("interval", "axis"),
                omega_sig,
                _a("deg/s", "1-sigma of omega (Gauss-Newton)"),
            ),
            "omega_norm": ("interval", np.linalg.norm(omega, axis=1), _a("deg/s", "|omega|")),
            "psi": (
                "interval",
                pa[:, 0],
                _a("deg", "precession angle psi(t0), P2 2-3-2 with phi=0"),
            ),
            "psi_sigma": ("interval", pa[:, 2], _a("deg", "1-sigma of psi")),
            "alpha": (
                "interval",
                pa[:, 1],
                _a("deg", "nutation angle alpha(t0), P2 2-3-2 with phi=0"),
            ),
            "alpha_sigma": ("interval", pa[:, 3], _a("deg", "1-sigma of alpha")),
            "alpha_range_ok": (
                "interval",
                np.array([r["alpha_range_ok"] for r in results]),
                _a("1", "a phi(t0)=0 solution with alpha in [0, 90 deg] fits the data"),
            ),
            "delta_J_sigma2": (
                "interval",
                np.array([r["delta_J_sigma2"] for r in results], float),
                _a("1", "(J_P2 - J_sun_gauge)/s^2; > 13.8 means no P2-form solution"),
            ),
            "J": ("interval", [r.J for r in R], _a("1", "J(b) at the optimum, P2 eq. (1.1)")),
            "sigma_J": ("interval", [r.sigma_J for r in R], _a("1", "sqrt(J/(3N-p)), P2")),
            "delta_S": (
                "interval",
                [r.delta_S for r in R],
                _a("deg", "arccos(1 - sigma_J^2/2), P2 eq. (1.4)"),
            ),
            "rms_angle": (
                "interval",
                [r["rms_angle"] for r in results],
                _a("deg", "RMS angle measured vs modelled Sun"),
            ),
            "delta_S_sun_gauge": (
                "interval",
                [r["free"].delta_S for r in results],
                _a("deg", "delta_S of the constant-omega fit without P2's phi=0 restriction"),
            ),
            "sun_body_t0": (
                ("interval", "axis"),
                np.array([_sun_body_t0(r["prob"], r["res"].x) for r in results]),
                _a("1", "fitted Sun direction in body axes at t0 (observable)"),
            ),
            "de_wall_s": (
                "interval",
                [r.de_wall_s for r in R],
                _a("s", "differential-evolution wall time"),
            ),
            "de_nfev": (
                "interval",
                [r.de_nfev for r in R],
                _a("1", "DE objective calls (whole population each)"),
            ),
            "interval_wall_s": (
                "interval",
                [r["wall_s"] for r in results],
                _a("s", "wall time of the interval"),
            ),
            # table 4
            "alpha_k": ("interval", pv("alpha_k", 0), _a("deg", "precession cone half-angle")),
            "alpha_k_sigma": ("interval", pv("alpha_k", 2), _a("deg", "1-sigma of alpha_k (MC)")),
            "alpha_k_inertial": (
                "interval",
                pv("alpha_k_inertial", 0),
                _a("deg", "cone half-angle of Y in inertial axes"),
            ),
            "precession_rate": (
                "interval",
                pv("precession_rate", 0),
                _a("deg/s", "precession rate"),
            ),
            "precession_rate_sigma": (
                "interval",
                pv("precession_rate", 2),
                _a("deg/s", "1-sigma (MC)"),
            ),
            "epsilon": ("interval", pv("epsilon", 0), _a("deg", "angle between K and the Sun")),
            "epsilon_sigma": ("interval", pv("epsilon", 2), _a("deg", "1-sigma (MC)")),
            "mu_p2_formula": (
                "interval",
                pv("mu_p2_formula", 1),
                _a("1", "MC mean of 1 - (w_n/w_y) ctg alpha_k (P2)"),
            ),
            "mu_p2_formula_sigma": (
                "interval",
                pv("mu_p2_formula", 2),
                _a("1", "MC sigma of mu_p2_formula"),
            ),
            "mu_precession": (
                "interval",
                pv("mu_precession", 1),
                _a("1", "MC mean of (w_n/w_y) ctg alpha_k - 1"),
            ),
            "mu_precession_sigma": (
                "interval",
                pv("mu_precession", 2),
                _a("1", "MC sigma of mu_precession"),
            ),
            "K_inertial": (
                ("interval", "axis"),
                np.array([p["K_inertial"] for p in prec]),
                _a("1", "cone axis / angular momentum direction, GCRS"),
            ),
            # series for the figures
            "vector_t": (("interval", "vector"), vt, _a("s", "time since t0 of each Sun vector")),
            "sun_meas": (
                ("interval", "vector", "axis"),
                _pad([r["data"].sun_meas for r in results], nmax),
                _a("1", "measured Sun vector, body axes (normalised)"),
            ),
            "sun_model": (
                ("interval", "vector", "axis"),
                _pad([r["sun_model"] for r in results], nmax),
                _a("1", "modelled Sun vector, body axes"),
            ),
            "dense_t": (
                ("interval", "sample"),
                np.array([r["dense"].t for r in results]),
                _a("s", "time since t0"),
            ),
            "y_axis_O2": (
                ("interval", "sample", "axis"),
                np.array([p["y_O2"] for p in prec]),
                _a("1", "body Y axis in O2 (hodograph, P2 fig. 11)"),
            ),
            "sun_O2": (
                ("interval", "sample", "axis"),
                np.array([r["dense"].sun_O2 for r in results]),
                _a("1", "Sun direction in O2"),
            ),
            "sun_inertial_t0": (
                ("interval", "axis"),
                np.array([r["dense"].sun_I[0] for r in results]),
                _a("1", "Sun direction at t0, GCRS"),
            ),
        },
        coords={
            "interval": idx,
            "axis": ["x", "y", "z"],
            # times are coordinates: netCDF keeps their units in the encoding
            "start": ("interval", start, {"long_name": "interval start (UTC)"}),
            "t0": ("interval", t0, {"long_name": "fit epoch: first valid Sun vector (UTC)"}),
            "tle_epoch": (
                "interval",
                np.array(
                    [np.datetime64(r["data"].tle.epoch.replace(tzinfo=None), "ns") for r in results]
                ),
                {"long_name": "epoch of the TLE used"},
            ),
        },
    )
    if model == "euler":
        ds["mu"] = ("interval", [r.x[5] for r in R], _a("1", "inertia ratio (Iy-Iz)/Ix, Euler fit"))
        ds["mu_sigma"] = ("interval", [r.sigma[5] for r in R], _a("1", "1-sigma of mu"))
        ds["kappa"] = ("interval", [r.x[6] for r in R], _a("1", "Iz/Ix, Euler fit"))
        ds["kappa_sigma"] = ("interval", [r.sigma[6] for r in R], _a("1", "1-sigma of kappa"))
    mags = [r["mag"] for r in results]
    for key, units, ln in (
        ("psi_full", "deg", "psi(t0), full attitude (Sun + magnetometer/IGRF)"),
        ("alpha_full", "deg", "alpha(t0), full attitude"),
        ("phi_full", "deg", "phi(t0), spin angle from the magnetometer"),
        ("mag_rms_deg", "deg", "RMS angle magnetometer vs IGRF after the Sun-line rotation"),
        ("triad_vs_model_median_deg", "deg", "median angle TRIAD vs fitted model attitude"),
    ):
        ds[key] = ("interval", [m[key] if m else np.nan for m in mags], _a(units, ln))
    ds["A_BI_t0_full"] = (
        ("interval", "row", "col"),
        np.array([m["A_BI_t0"] if m else np.full((3, 3), np.nan) for m in mags]),
        _a("1", "A_BI at t0 from Sun fit + magnetometer"),
    )
    names = list(R[0].names)
    ds = ds.assign_coords(parameter=names)
    ds["params"] = (
        ("interval", "parameter"),
        np.array([r.x for r in R]),
        _a("mixed", "fitted b (deg/s, deg, 1)"),
    )
    ds["params_cov"] = (
        ("interval", "parameter", "parameter_2"),
        np.array([r.cov for r in R]),
        _a("mixed", "Gauss-Newton covariance of params"),
    )
    ds = ds.assign_coords(parameter_2=names)
    scenario = json.dumps(
        {
            "model": model,
            "intervals": [[r["data"].start.isoformat(), r["data"].duration_s] for r in results],
            "tles": [list(r["data"].tle.lines) for r in results],
        }
    )
    if is_p2:
        _add_p2_reference(ds)
    for name in ("interval", "axis", "parameter", "parameter_2"):
        ds[name].attrs.setdefault("units", "1")
        ds[name].attrs.setdefault("long_name", name.replace("_", " "))
    ds.attrs.update(
        provenance(
            seed=seed,
            data_source=telemetry.attrs.get("data_source", "unknown"),
            model=model,
            frames_source=telemetry.attrs.get("source", ""),
            frame_counts=telemetry.attrs.get("frame_counts", ""),
            de_settings=json.dumps({"F": 0.5, "CR": 0.9, **sizes}),
            sampler="scipy.optimize.differential_evolution (F=0.5, CR=0.9), Latin hypercube",
            scenario=scenario,
            scenario_digest=hashlib.sha256(scenario.encode()).hexdigest()[:16],
            title=f"BugSat-1 rotation reconstruction ({model})",
            references="P2: Belokonov & Lomaka 2023, DOI 10.31857/S0002338823020051",
        )
    )
    return ds


def _add_p2_reference(ds):
    ref = p2_reference()
    t3, t4 = ref["table3"], ref["table4"]
    ds["p2_omega"] = (
        ("interval", "axis"),
        [r["omega_deg_s"] for r in t3],
        _a("deg/s", "P2 table 3 omega(t0)"),
    )
    ds["p2_omega_sigma"] = (
        ("interval", "axis"),
        np.array([r["domega_1e-3_deg_s"] for r in t3]) * 1e-3,
        _a("deg/s", "P2 table 3 delta omega"),
    )
    for key, src, units in (
        ("p2_psi", "psi_deg", "deg"),
        ("p2_psi_sigma", "dpsi_deg", "deg"),
        ("p2_alpha", "alpha_deg", "deg"),
        ("p2_alpha_sigma", "dalpha_deg", "deg"),
        ("p2_sigma_J", "sigma_J", "1"),
        ("p2_delta_S", "delta_S_deg", "deg"),
    ):
        ds[key] = ("interval", [r[src] for r in t3], _a(units, f"P2 table 3 {src}"))
    for key, src, units in (
        ("p2_alpha_k", "alpha_k_deg", "deg"),
        ("p2_precession_rate", "precession_rate_deg_s", "deg/s"),
        ("p2_epsilon", "epsilon_deg", "deg"),
        ("p2_mu_mean", "mu_mean", "1"),
        ("p2_mu_sigma", "mu_sigma", "1"),
    ):
        ds[key] = ("interval", [r[src] for r in t4], _a(units, f"P2 table 4 {src}"))
    refs = {
        "n_vectors": ("P2 table 1", [n for _, _, n in P2_INTERVALS]),
        "omega": ("P2 table 3", np.array([r["omega_deg_s"] for r in t3]).ravel().tolist()),
        "omega_norm": ("P2 table 3", [r["omega_norm_deg_s"] for r in t3]),
        "psi": ("P2 table 3", [r["psi_deg"] for r in t3]),
        "alpha": ("P2 table 3", [r["alpha_deg"] for r in t3]),
        "sigma_J": ("P2 table 3", [r["sigma_J"] for r in t3]),
        "delta_S": ("P2 table 3", [r["delta_S_deg"] for r in t3]),
        "alpha_k": ("P2 table 4", [r["alpha_k_deg"] for r in t4]),
        "precession_rate": ("P2 table 4", [r["precession_rate_deg_s"] for r in t4]),
        "epsilon": ("P2 table 4", [r["epsilon_deg"] for r in t4]),
        "mu" if "mu" in ds else "mu_p2_formula": ("P2 table 4", [r["mu_mean"] for r in t4]),
    }
    for name, (label, value) in refs.items():
        ds[name].attrs["paper_label"] = label
        ds[name].attrs["paper_value"] = np.asarray(value, dtype=float)
    ds["p2_n_vectors"] = (
        "interval",
        [n for _, _, n in P2_INTERVALS],
        _a("1", "P2 table 1 vectors"),
    )
    ds.attrs["p2_reference"] = json.dumps({"table3": t3, "table4": t4, "summary": ref["summary"]})


def joint_fit(results, max_nfev=60):
    """All intervals' Euler parameters with shared ``(mu, kappa)`` by least squares.

    Starts from the per-interval Euler fits (``reconstruct(..., model="euler")``
    internals); parameters ``[b_1 (5), ..., b_n (5), mu, kappa]``.
    """
    from scipy.optimize import least_squares

    t_start = time.perf_counter()
    probs = [dataclasses.replace(r["prob"], bounds=tuple(r["prob"].bounds)) for r in results]
    xs = [r["res"].x for r in results]
    n = len(probs)
    mu0 = np.average([x[5] for x in xs], weights=[1 / r["res"].sigma[5] ** 2 for r in results])
    ka0 = np.average([x[6] for x in xs], weights=[1 / r["res"].sigma[6] ** 2 for r in results])
    z0 = np.concatenate([np.concatenate([x[:5] for x in xs]), [mu0, ka0]])

    def unpack(z, i):
        return np.r_[z[5 * i : 5 * i + 5], z[-2:]]

    def fun(z):
        return np.concatenate([F.residuals(p, unpack(z, i))[0] for i, p in enumerate(probs)])

    def jac(z):
        rows = []
        for i, p in enumerate(probs):
            Gi = F._fd_jacobian(p, unpack(z, i))
            block = np.zeros((Gi.shape[0], len(z)))
            block[:, 5 * i : 5 * i + 5] = Gi[:, :5]
            block[:, -2:] = Gi[:, 5:]
            rows.append(block)
        return np.vstack(rows)

    scale = np.concatenate([np.tile([0.01, 0.01, 0.01, 1, 1], n), [0.01, 0.01]])
    ls = least_squares(fun, z0, jac=jac, method="lm", x_scale=scale, max_nfev=max_nfev)
    z = ls.x
    G = jac(z)
    J = float(np.sum(ls.fun**2))
    nvec = sum(p.n for p in probs)
    cov = F.gauss_newton_covariance(G, J, nvec)
    sig = np.sqrt(np.diag(cov))
    dS = []
    for i, p in enumerate(probs):
        Ji = float(np.sum(F.residuals(p, unpack(z, i)) ** 2))
        dS.append(float(F.delta_S(F.sigma_J(Ji, p.n, 5))))
    return {
        "mu": float(z[-2]),
        "mu_sigma": float(sig[-2]),
        "kappa": float(z[-1]),
        "kappa_sigma": float(sig[-1]),
        "omega": np.array([z[5 * i : 5 * i + 3] for i in range(n)]),
        "omega_sigma": np.array([sig[5 * i : 5 * i + 3] for i in range(n)]),
        "delta_S": np.array(dS),
        "J": J,
        "wall_s": time.perf_counter() - t_start,
        "x": z,
    }


#: where ``python -m aocs_lib.telemetry.fetch`` puts real downloads (relative to the
#: working folder: user data never goes into the installed package)
RAW_DIR = Path("data") / "bugsat1" / "raw"


def default_data_paths(raw_dir=RAW_DIR):
    """(frames, tles, kind): real data in ``raw_dir`` when present, else the shipped
    synthetic set (package data)."""
    raw = Path(raw_dir)
    frames = sorted(raw.glob("frames_*.json")) + sorted(raw.glob("*.csv")) if raw.exists() else []
    tle = raw / "tle_40014.txt"  # a validated history (fetch --tle-history)
    if frames and tle.exists():
        return [str(f) for f in frames], str(tle), "real"
    root = data_path("bugsat1")
    return (
        str(root / "bugsat1_synthetic_frames.json"),
        str(root / "bugsat1_synthetic_tle.txt"),
        "synthetic",
    )


_ = _dt  # datetime is part of the public types (intervals accept datetimes)


def compare_with_truth(result, truth):
    """Errors of a :func:`reconstruct` result against the synthetic truth, per interval.

    Observables only where the Sun-only fit cannot see more: the Sun in body
    axes at t0 and the angle epsilon between K (angular momentum) and the Sun;
    the body rate at t0 (for the constant-omega model also against the true
    interval-mean rate); mu; the full attitude at t0 once the magnetometer has
    fixed the rotation about the Sun line.

    Parameters
    ----------
    result : Dataset from :func:`reconstruct` on the synthetic frames
    truth : Dataset ``data/bugsat1/bugsat1_synthetic_truth.nc``
    """
    from aocs_lib.physics.rotations import dcm_from_quat
    from aocs_lib.telemetry.synthetic import truth_state_at

    rows = []
    for i in range(result.sizes["interval"]):
        # the truth interval is the one whose start matches (results number from 1)
        dt_start = np.abs(
            (truth["start"].values - result["start"].values[i]) / np.timedelta64(1, "s")
        )
        k = int(np.argmin(dt_start))
        if dt_start[k] > 1.0:
            raise ValueError(
                f"result interval starting {result['start'].values[i]} is not in the truth file"
            )
        t0 = result["t0"].values[i].astype("datetime64[us]").astype(_dt.datetime)
        t0 = t0.replace(tzinfo=_dt.timezone.utc)
        A, w = truth_state_at(truth, int(k), [t0])
        sun_I = result["sun_inertial_t0"].values[i]
        sb_true = A[0] @ sun_I
        inertia = truth["inertia"].values[k]
        h_I = A[0].T @ (inertia * w[0])
        eps_true = np.degrees(np.arccos(np.clip(h_I @ sun_I / np.linalg.norm(h_I), -1, 1)))
        # true interval-mean body rate (what the constant-omega model can return)
        sel = truth["beacon_interval"].values == k
        w_mean = truth["beacon_omega"].values[sel].mean(axis=0)
        sb_fit = result["sun_body_t0"].values[i]
        row = {
            "interval": int(k + 1),
            "omega_true": np.degrees(w[0]),
            "omega_err": result["omega"].values[i] - np.degrees(w[0]),
            "omega_z": (result["omega"].values[i] - np.degrees(w[0]))
            / result["omega_sigma"].values[i],
            "omega_mean_true": w_mean,
            "omega_err_vs_mean": result["omega"].values[i] - w_mean,
            "sun_body_err_deg": float(np.degrees(np.arccos(np.clip(sb_fit @ sb_true, -1, 1)))),
            "epsilon_true": float(eps_true),
            "epsilon_err": float(result["epsilon"].values[i] - eps_true),
            "mu_true": float(truth["mu"].values[k]),
            "p2_reachable_true": bool(truth["p2_reachable"].values[k]),
        }
        if "mu" in result:
            row["mu_err"] = float(result["mu"].values[i] - truth["mu"].values[k])
        A_full = result["A_BI_t0_full"].values[i]
        if np.all(np.isfinite(A_full)):
            row["attitude_err_full_deg"] = float(np.degrees(angle_between_dcms(A_full, A[0])))
        rows.append(row)
    _ = dcm_from_quat
    return rows
