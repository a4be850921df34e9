"""Rotation from Sun-sensor telemetry in one call: :func:`reconstruct` (docs/conventions.md §4).

Orchestration only; every step is a function that can be called alone on one
interval:

1. :func:`read_telemetry` - SatNOGS frames (:mod:`~aocs_lib.telemetry.frames`, any
   satellite of :data:`~aocs_lib.telemetry.decoders.DECODERS`) or a plain table
   (:mod:`~aocs_lib.telemetry.table`) -> telemetry Dataset;
2. :func:`~aocs_lib.telemetry.intervals.interval_data` - an interval's Sun vectors,
   the TLE at or before its start, SGP4, DE421 Sun, O2;
3. :func:`~aocs_lib.telemetry.fit.fit_interval` - the constant-omega model in the Sun
   gauge, then the model asked for (P2's constant omega with phi(t0) = 0, or the
   torque-free Euler model) -> :class:`~aocs_lib.telemetry.fit.IntervalFit`;
4. :func:`~aocs_lib.telemetry.precession.precession` - table-4 quantities;
5. :func:`~aocs_lib.telemetry.attitude.magnetometer_fit` - the rotation about the
   Sun line from the magnetometer against IGRF-14;
6. :mod:`~aocs_lib.telemetry.results` - one Dataset, one group of variables per step.

:func:`joint_fit` refits all intervals' Euler parameters with shared inertia ratios.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import xarray as xr

from aocs_lib.io import data_path
from aocs_lib.telemetry import fit as F
from aocs_lib.telemetry.attitude import magnetometer_fit
from aocs_lib.telemetry.decoders import DECODERS
from aocs_lib.telemetry.fit import CHI2_2_999, euler_bounds, fit_interval, reconstruct_sizes
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.intervals import interval_data, parse_intervals
from aocs_lib.telemetry.precession import precession
from aocs_lib.telemetry.results import IntervalResult, JointFit, results_dataset
from aocs_lib.telemetry.table import is_table, read_table
from aocs_lib.telemetry.tle import TLE, read_tles, tles_of

__all__ = [
    "CHI2_2_999",
    "RAW_DIR",
    "default_data_paths",
    "euler_bounds",
    "joint_fit",
    "read_telemetry",
    "reconstruct",
    "reconstruct_interval",
]

#: variables every telemetry Dataset has, whichever source it came from
TELEMETRY_VARIABLES = ("sun_body", "sun_valid")


def read_telemetry(source, satellite=None):
    """Telemetry Dataset from SatNOGS frames or a plain telemetry table.

    Parameters
    ----------
    source : path(s), text, parsed JSON, pandas.DataFrame or xarray.Dataset
        SatNOGS exports (:func:`~aocs_lib.telemetry.frames.read_frames`), a table with
        the columns of :data:`~aocs_lib.telemetry.table.TABLE_COLUMNS` (a DataFrame, or
        a CSV file whose header names ``time_utc``), or a telemetry Dataset already
        read (returned as it is).
    satellite : str, optional
        Decoder of the frames (:data:`~aocs_lib.telemetry.decoders.DECODERS`; default
        the registry's only one); not used for a table.

    Raises
    ------
    ValueError
        For a Dataset without ``time``, ``sun_body`` and ``sun_valid``, an unknown
        satellite, or a bad table.
    """
    if isinstance(source, xr.Dataset):
        missing = [v for v in ("time", *TELEMETRY_VARIABLES) if v not in source.variables]
        if missing:
            raise ValueError(
                f"telemetry Dataset lacks {missing}; expected the Dataset of read_frames "
                "or read_table"
            )
        return source
    if is_table(source):
        return read_table(source)
    return read_frames(source, satellite)


def reconstruct_interval(data, model="constant_omega", *, seed=0, sizes="paper"):
    """Fit, precession and magnetometer on one interval.

    Parameters
    ----------
    data : IntervalData
    model : {"constant_omega", "euler"}
    seed : int
    sizes : profile name, Profile or ReconstructSizes

    Returns
    -------
    IntervalResult
    """
    _check_model(model)
    sizes = reconstruct_sizes(sizes)
    t_start = time.perf_counter()
    fit = fit_interval(data, model, seed=seed, sizes=sizes)
    prec = precession(fit, n_mc=sizes.n_mc, seed=seed)
    mag = magnetometer_fit(fit)
    return IntervalResult(fit, prec, mag, time.perf_counter() - t_start)


def reconstruct(
    source,
    tles,
    intervals,
    *,
    model="constant_omega",
    seed=0,
    profile="paper",
    tle_mode="latest",
    joint=False,
    progress=False,
    satellite=None,
):
    """Reconstruct a satellite's rotation over each interval (P2 tables 3 and 4 and past them).

    Parameters
    ----------
    source : frames, table or telemetry Dataset
        What :func:`read_telemetry` takes: SatNOGS exports (paths, text, parsed
        JSON), a telemetry table (DataFrame or CSV path; ``time_utc``, ``sun_x``,
        ``sun_y``, ``sun_z``, optional ``mag_x``, ``mag_y``, ``mag_z`` [nT]), or the
        Dataset of ``read_frames`` / ``read_table``.
    tles : path or sequence of :class:`aocs_lib.telemetry.tle.TLE`
    intervals : sequence of (start_utc, duration_s)
        ISO strings with a zone, tz-aware datetimes or datetime64 (UTC); required
        (P2's: :func:`aocs_lib.papers.p2.intervals`).
    model : {"constant_omega", "euler"}
        P2's constant body rate, or the torque-free Euler model with inertia
        ratios ``mu = (Iy - Iz)/Ix`` and ``kappa = Iz/Ix``.
    seed : int
        Seed of every DE run and Monte Carlo draw.
    profile : str, Profile or ReconstructSizes
        Run sizes: ``aocs_lib.profiles.profile(profile).reconstruct`` for a name
        (``"paper"``, ``"quick"``), or the sizes themselves.
    tle_mode : {"latest", "nearest"}
    joint : bool
        With ``model="euler"``, also fit all intervals with shared inertia
        ratios (``mu_joint``, ``kappa_joint``).
    satellite : str, optional
        Frame decoder (:data:`aocs_lib.telemetry.decoders.DECODERS`; default the
        registry's only one).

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
        dense hodographs for the figures (see :mod:`aocs_lib.telemetry.results`).
    """
    # every argument is checked before the first (minutes long) fit
    _check_model(model)
    sizes = reconstruct_sizes(profile)
    if joint and model != "euler":
        raise ValueError(
            f"joint=True fits shared inertia ratios; it needs model='euler', not {model!r}"
        )
    if tle_mode not in ("latest", "nearest"):
        raise ValueError(f"tle_mode = {tle_mode!r}; expected 'latest' or 'nearest'")
    ivs = parse_intervals(intervals)
    telemetry = read_telemetry(source, satellite)
    if isinstance(tles, (str, os.PathLike)):
        tle_list = read_tles(tles)
    else:
        tle_list = list(tles) if isinstance(tles, (list, tuple)) else None
        if tle_list is None or not all(isinstance(t, TLE) for t in tle_list):
            raise ValueError(
                f"tles = {str(tles)[:60]!r}; expected the path of a TLE history or a list of "
                "TLE (aocs_lib.telemetry.tle.read_tles)"
            )
    if not tle_list:
        raise ValueError("tles is empty; give the TLE history of the satellite")
    label = str(tles) if isinstance(tles, (str, os.PathLike)) else "the TLEs given"
    tle_list = tles_of(tle_list, telemetry.attrs.get("norad"), label)  # its own orbit only
    iterator = enumerate(ivs)
    if progress:
        from aocs_lib.progress import tqdm

        iterator = tqdm(list(iterator), desc=f"reconstruct ({model})")
    results = []
    for k, (start, duration) in iterator:
        data = interval_data(telemetry, tle_list, start, duration, k, tle_mode)
        results.append(reconstruct_interval(data, model, seed=seed, sizes=sizes))
    jf = joint_fit([r.fit for r in results]) if joint else None
    return results_dataset(
        results, model=model, telemetry=telemetry, seed=seed, sizes=sizes, joint=jf
    )


def _check_model(model) -> None:
    if model not in F.MODELS:
        raise ValueError(f"model {model!r} unknown; expected one of {F.MODELS}")


def joint_fit(fits, max_nfev=60):
    """All intervals' Euler parameters with shared ``(mu, kappa)`` by least squares.

    Starts from the per-interval Euler fits; parameters ``[b_1 (5), ..., b_n (5), mu,
    kappa]``, Levenberg-Marquardt, Gauss-Newton covariance.

    Parameters
    ----------
    fits : sequence of IntervalFit with ``model == "euler"``

    Returns
    -------
    JointFit
    """
    from scipy.optimize import least_squares

    not_euler = [i + 1 for i, f in enumerate(fits) if f.model != "euler"]
    if not_euler:
        raise ValueError(f"joint_fit needs Euler fits; intervals {not_euler} are not")
    t_start = time.perf_counter()
    probs = [dataclasses.replace(f.problem, bounds=tuple(f.problem.bounds)) for f in fits]
    xs = [f.result.x for f in fits]
    n = len(probs)
    mu0 = np.average([x[5] for x in xs], weights=[1 / f.result.sigma[5] ** 2 for f in fits])
    ka0 = np.average([x[6] for x in xs], weights=[1 / f.result.sigma[6] ** 2 for f in fits])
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
    return JointFit(
        mu=float(z[-2]),
        mu_sigma=float(sig[-2]),
        kappa=float(z[-1]),
        kappa_sigma=float(sig[-1]),
        omega=np.array([z[5 * i : 5 * i + 3] for i in range(n)]),
        omega_sigma=np.array([sig[5 * i : 5 * i + 3] for i in range(n)]),
        delta_S=np.array(dS),
        J=J,
        wall_s=time.perf_counter() - t_start,
        x=z,
    )


#: where ``python -m aocs_lib fetch`` puts real downloads (relative to the
#: working folder: user data never goes into the installed package)
RAW_DIR = Path("data") / "bugsat1" / "raw"


def default_data_paths(raw_dir=RAW_DIR):
    """(frames, tles, kind) of BugSat-1: real downloads in ``raw_dir`` when present,
    else the shipped synthetic set (package data).

    Parameters
    ----------
    raw_dir : path
        Folder of ``fetch`` output: ``frames_*.json`` (or SatNOGS ``*.csv`` exports)
        and a TLE history ``tle_40014.txt``; relative paths are taken from the
        working folder.

    Returns
    -------
    frames : list of str or str; tles : str; kind : {"real", "synthetic"}
    """
    raw = Path(raw_dir)
    frames = sorted(raw.glob("frames_*.json")) + sorted(raw.glob("*.csv")) if raw.exists() else []
    tle = raw / f"tle_{DECODERS['bugsat1'].norad}.txt"  # a validated history (--tle-history)
    if frames and tle.exists():
        return [str(f) for f in frames], str(tle), "real"
    root = data_path("bugsat1")
    return (
        str(root / "bugsat1_synthetic_frames.json"),
        str(root / "bugsat1_synthetic_tle.txt"),
        "synthetic",
    )
