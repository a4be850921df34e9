"""Results of a reconstruction as a labelled Dataset, one group of variables per function.

Each function takes the per-interval results of one step (in interval order) and
returns an ``xarray.Dataset`` over ``interval`` (numbered from 1) whose variables
carry ``units`` and ``long_name``:

* :func:`interval_variables` - :class:`~aocs_lib.telemetry.intervals.IntervalData`:
  start, fit epoch, TLE epoch, length, vector count;
* :func:`fit_variables` - :class:`~aocs_lib.telemetry.fit.IntervalFit`: body rate,
  J, sigma_J, delta_S, parameters and covariance, DE statistics (mu, kappa for Euler);
* :func:`p2_form_variables` - the same fits in P2's phi(t0) = 0 form: psi, alpha,
  their errors, whether the form fits;
* :func:`precession_variables` - :class:`~aocs_lib.telemetry.precession.Precession`:
  table-4 quantities;
* :func:`magnetometer_variables` - :class:`~aocs_lib.telemetry.attitude.MagnetometerFit`
  (or None): the full attitude;
* :func:`series_variables` - measured and modelled Sun vectors, hodographs (figures);
* :func:`joint_variables` - :class:`JointFit`.

:func:`results_dataset` puts them together with the provenance attrs: what
:func:`aocs_lib.telemetry.reconstruct` returns.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.telemetry.fit import DE_MUTATION, DE_RECOMBINATION, UNITS

__all__ = [
    "IntervalResult",
    "JointFit",
    "interval_variables",
    "fit_variables",
    "p2_form_variables",
    "precession_variables",
    "magnetometer_variables",
    "series_variables",
    "joint_variables",
    "results_dataset",
]

AXES = ("axis", ["x", "y", "z"], {"units": "1", "long_name": "axis"})


@dataclass(frozen=True)
class IntervalResult:
    """Everything reconstructed on one interval.

    Attributes
    ----------
    fit : IntervalFit
    precession : Precession
    magnetometer : MagnetometerFit or None
        None without a usable magnetometer.
    wall_s : float
        Wall time of the three steps [s].
    """

    fit: object
    precession: object
    magnetometer: object
    wall_s: float


@dataclass(frozen=True)
class JointFit:
    """All intervals' Euler parameters with shared inertia ratios (:func:`joint_fit`).

    Attributes
    ----------
    mu, mu_sigma, kappa, kappa_sigma : float
        Shared ``(Iy - Iz)/Ix`` and ``Iz/Ix`` with their 1-sigma [1].
    omega, omega_sigma : (n, 3) arrays
        Body rate at each interval's t0 and 1-sigma [deg/s].
    delta_S : (n,) array
        P2's delta_S of each interval under the joint parameters [deg].
    J : float
        Total cost.
    wall_s : float
    x : array
        ``[b_1 (5), ..., b_n (5), mu, kappa]``.
    """

    mu: float
    mu_sigma: float
    kappa: float
    kappa_sigma: float
    omega: np.ndarray
    omega_sigma: np.ndarray
    delta_S: np.ndarray
    J: float
    wall_s: float
    x: np.ndarray


def _a(units, long_name):
    return {"units": units, "long_name": long_name}


def _utc64(t):
    return np.datetime64(t.replace(tzinfo=None), "ns")


def _index(n):
    return {"interval": ("interval", np.arange(1, n + 1), {"units": "1", "long_name": "interval"})}


def _parameters(names):
    """The ``parameter`` coordinates, each parameter's unit beside it (``parameter_units``)."""
    return {
        "parameter": ("parameter", names, {"units": "1", "long_name": "parameter"}),
        "parameter_2": ("parameter_2", names, {"units": "1", "long_name": "parameter 2"}),
        "parameter_units": (
            "parameter",
            [UNITS[n] for n in names],
            {"units": "1", "long_name": "unit of each fitted parameter"},
        ),
    }


def _pad(arrays, width, fill=np.nan):
    out = np.full((len(arrays), width) + np.shape(arrays[0])[1:], fill, dtype=float)
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out


def interval_variables(data):
    """Interval length and vector count; start, fit epoch and TLE epoch as coordinates.

    Parameters
    ----------
    data : sequence of IntervalData
    """
    return xr.Dataset(
        {
            "duration_s": ("interval", [d.duration_s for d in data], _a("s", "interval length")),
            "n_vectors": ("interval", [d.n for d in data], _a("1", "valid Sun vectors")),
        },
        coords={
            **_index(len(data)),
            # times are coordinates: netCDF keeps their units in the encoding
            "start": (
                "interval",
                np.array([_utc64(d.start) for d in data]),
                {"long_name": "interval start (UTC)"},
            ),
            "t0": (
                "interval",
                np.array([_utc64(d.t0) for d in data]),
                {"long_name": "fit epoch: first valid Sun vector (UTC)"},
            ),
            "tle_epoch": (
                "interval",
                np.array([_utc64(d.tle.epoch) for d in data]),
                {"long_name": "epoch of the TLE used"},
            ),
        },
    )


def fit_variables(fits):
    """Fitted body rate, cost and errors, parameters and covariance, DE statistics.

    Parameters
    ----------
    fits : sequence of IntervalFit (one model)
    """
    R = [f.result for f in fits]
    omega = np.array([r.x[:3] for r in R])
    names = list(R[0].names)
    ds = xr.Dataset(
        {
            "omega": (
                ("interval", "axis"),
                omega,
                _a("deg/s", "body rate at t0 (constant-omega: interval value)"),
            ),
            "omega_sigma": (
                ("interval", "axis"),
                np.array([r.sigma[:3] for r in R]),
                _a("deg/s", "1-sigma of omega (Gauss-Newton)"),
            ),
            "omega_norm": ("interval", np.linalg.norm(omega, axis=1), _a("deg/s", "|omega|")),
            "J": ("interval", [r.J for r in R], _a("1", "J(b) at the optimum, P2 eq. (1.1)")),
            "sigma_J": ("interval", [r.sigma_J for r in R], _a("1", "sqrt(J/(3N-p)), P2")),
            "delta_S": (
                "interval",
                [r.delta_S for r in R],
                _a("deg", "arccos(1 - sigma_J^2/2), P2 eq. (1.4)"),
            ),
            "rms_angle": (
                "interval",
                [f.rms_angle_deg for f in fits],
                _a("deg", "RMS angle measured vs modelled Sun"),
            ),
            "delta_S_sun_gauge": (
                "interval",
                [f.sun_gauge.delta_S for f in fits],
                _a("deg", "delta_S of the constant-omega fit without P2's phi=0 restriction"),
            ),
            "sun_body_t0": (
                ("interval", "axis"),
                np.array([f.sun_body_t0 for f in fits]),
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
            "params": (
                ("interval", "parameter"),
                np.array([r.x for r in R]),
                _a("see parameter_units", "fitted b, each in its unit (parameter_units)"),
            ),
            "params_cov": (
                ("interval", "parameter", "parameter_2"),
                np.array([r.cov for r in R]),
                _a(
                    "see parameter_units",
                    "Gauss-Newton covariance of params (the units of its row and column)",
                ),
            ),
        },
        coords={**_index(len(fits)), "axis": AXES, **_parameters(names)},
    )
    if fits[0].model == "euler":
        ds["mu"] = ("interval", [r.x[5] for r in R], _a("1", "inertia ratio (Iy-Iz)/Ix, Euler fit"))
        ds["mu_sigma"] = ("interval", [r.sigma[5] for r in R], _a("1", "1-sigma of mu"))
        ds["kappa"] = ("interval", [r.x[6] for r in R], _a("1", "Iz/Ix, Euler fit"))
        ds["kappa_sigma"] = ("interval", [r.sigma[6] for r in R], _a("1", "1-sigma of kappa"))
    return ds


def p2_form_variables(fits):
    """P2's phi(t0) = 0 form of each fit: psi, alpha and their errors, and whether it fits.

    Parameters
    ----------
    fits : sequence of IntervalFit
    """
    return xr.Dataset(
        {
            "psi": (
                "interval",
                np.array([f.psi_deg for f in fits], float),
                _a("deg", "precession angle psi(t0), P2 2-3-2 with phi=0"),
            ),
            "psi_sigma": (
                "interval",
                np.array([f.psi_sigma_deg for f in fits], float),
                _a("deg", "1-sigma of psi"),
            ),
            "alpha": (
                "interval",
                np.array([f.alpha_deg for f in fits], float),
                _a("deg", "nutation angle alpha(t0), P2 2-3-2 with phi=0"),
            ),
            "alpha_sigma": (
                "interval",
                np.array([f.alpha_sigma_deg for f in fits], float),
                _a("deg", "1-sigma of alpha"),
            ),
            "alpha_range_ok": (
                "interval",
                np.array([f.alpha_range_ok for f in fits]),
                _a("1", "a phi(t0)=0 solution with alpha in [0, 90 deg] fits the data"),
            ),
            "delta_J_sigma2": (
                "interval",
                np.array([f.delta_J_sigma2 for f in fits], float),
                _a("1", "(J_P2 - J_sun_gauge)/s^2; > 13.8 means no P2-form solution"),
            ),
        },
        coords=_index(len(fits)),
    )


def precession_variables(precessions):
    """Table-4 quantities: cone half-angle, precession rate (ours and P2's definition),
    angle K-Sun, mu by formula.

    Parameters
    ----------
    precessions : sequence of Precession
    """
    P = precessions

    def values(name, part):
        return np.array([getattr(getattr(p, name), part) for p in P], dtype=float)

    return xr.Dataset(
        {
            "alpha_k": (
                "interval",
                values("alpha_k_deg", "value"),
                _a("deg", "precession cone half-angle"),
            ),
            "alpha_k_sigma": (
                "interval",
                values("alpha_k_deg", "sigma"),
                _a("deg", "1-sigma of alpha_k (MC)"),
            ),
            "alpha_k_inertial": (
                "interval",
                values("alpha_k_inertial_deg", "value"),
                _a("deg", "cone half-angle of Y in inertial axes"),
            ),
            "precession_rate": (
                "interval",
                values("precession_rate_deg_s", "value"),
                _a(
                    "deg/s",
                    "precession rate, ours: inertial rate of body Y about K "
                    "(Euler: mean psi' about H; constant omega: = |omega|)",
                ),
            ),
            "precession_rate_sigma": (
                "interval",
                values("precession_rate_deg_s", "sigma"),
                _a("deg/s", "1-sigma (MC)"),
            ),
            "precession_rate_p2_definition": (
                "interval",
                values("precession_rate_p2_definition_deg_s", "value"),
                _a(
                    "deg/s",
                    "precession rate, P2's definition: |omega| = sqrt(wx^2 + wy^2 + wz^2), "
                    "rate of body Y about omega under constant omega (Euler: mean |omega(t)|)",
                ),
            ),
            "precession_rate_p2_definition_sigma": (
                "interval",
                values("precession_rate_p2_definition_deg_s", "sigma"),
                _a("deg/s", "1-sigma of precession_rate_p2_definition (MC)"),
            ),
            "epsilon": (
                "interval",
                values("epsilon_deg", "value"),
                _a("deg", "angle between K and the Sun"),
            ),
            "epsilon_sigma": (
                "interval",
                values("epsilon_deg", "sigma"),
                _a("deg", "1-sigma (MC)"),
            ),
            "mu_p2_formula": (
                "interval",
                values("mu_p2_formula", "mean"),
                _a("1", "MC mean of 1 - (w_n/w_y) ctg alpha_k (P2)"),
            ),
            "mu_p2_formula_sigma": (
                "interval",
                values("mu_p2_formula", "sigma"),
                _a("1", "MC sigma of mu_p2_formula"),
            ),
            "mu_precession": (
                "interval",
                values("mu_precession", "mean"),
                _a("1", "MC mean of (w_n/w_y) ctg alpha_k - 1"),
            ),
            "mu_precession_sigma": (
                "interval",
                values("mu_precession", "sigma"),
                _a("1", "MC sigma of mu_precession"),
            ),
            "K_inertial": (
                ("interval", "axis"),
                np.array([p.K_inertial for p in P]),
                _a("1", "cone axis / angular momentum direction, GCRS"),
            ),
        },
        coords={**_index(len(P)), "axis": AXES},
    )


_MAGNETOMETER = (
    ("psi_full", "psi_full_deg", "deg", "psi(t0), full attitude (Sun + magnetometer/IGRF)"),
    ("alpha_full", "alpha_full_deg", "deg", "alpha(t0), full attitude"),
    ("phi_full", "phi_full_deg", "deg", "phi(t0), spin angle from the magnetometer"),
    (
        "mag_rms_deg",
        "mag_rms_deg",
        "deg",
        "RMS angle magnetometer vs IGRF after the Sun-line rotation",
    ),
    (
        "triad_vs_model_median_deg",
        "triad_vs_model_median_deg",
        "deg",
        "median angle TRIAD vs fitted model attitude",
    ),
)


def magnetometer_variables(mags):
    """Full attitude at t0 from the magnetometer; NaN where an interval has none.

    Parameters
    ----------
    mags : sequence of MagnetometerFit or None
    """
    ds = xr.Dataset(
        {
            name: (
                "interval",
                [getattr(m, field) if m else np.nan for m in mags],
                _a(units, long_name),
            )
            for name, field, units, long_name in _MAGNETOMETER
        },
        coords=_index(len(mags)),
    )
    ds["A_BI_t0_full"] = (
        ("interval", "row", "col"),
        np.array([m.A_BI_t0 if m else np.full((3, 3), np.nan) for m in mags]),
        _a("1", "A_BI at t0 from Sun fit + magnetometer"),
    )
    return ds


def series_variables(fits, precessions):
    """Series for the figures: Sun vectors measured and modelled, hodographs on a grid.

    Parameters
    ----------
    fits : sequence of IntervalFit
    precessions : sequence of Precession (their ``dense`` grids and Y axes)
    """
    n = len(fits)
    data = [f.data for f in fits]
    nmax = max(d.n for d in data)
    vt = np.full((n, nmax), np.nan)
    for i, d in enumerate(data):
        vt[i, : d.n] = d.t
    return xr.Dataset(
        {
            "vector_t": (("interval", "vector"), vt, _a("s", "time since t0 of each Sun vector")),
            "sun_meas": (
                ("interval", "vector", "axis"),
                _pad([d.sun_meas for d in data], nmax),
                _a("1", "measured Sun vector, body axes (normalised)"),
            ),
            "sun_model": (
                ("interval", "vector", "axis"),
                _pad([f.sun_model for f in fits], nmax),
                _a("1", "modelled Sun vector, body axes"),
            ),
            "dense_t": (
                ("interval", "sample"),
                np.array([p.dense.t for p in precessions]),
                _a("s", "time since t0"),
            ),
            "y_axis_O2": (
                ("interval", "sample", "axis"),
                np.array([p.y_O2 for p in precessions]),
                _a("1", "body Y axis in O2 (hodograph, P2 fig. 11)"),
            ),
            "sun_O2": (
                ("interval", "sample", "axis"),
                np.array([p.dense.sun_O2 for p in precessions]),
                _a("1", "Sun direction in O2"),
            ),
            "sun_inertial_t0": (
                ("interval", "axis"),
                np.array([p.dense.sun_I[0] for p in precessions]),
                _a("1", "Sun direction at t0, GCRS"),
            ),
        },
        coords={**_index(n), "axis": AXES},
    )


def joint_variables(joint):
    """Shared inertia ratios and per-interval rates of a :class:`JointFit`."""
    n = len(joint.delta_S)
    return xr.Dataset(
        {
            "mu_joint": ((), joint.mu, _a("1", "inertia ratio (Iy-Iz)/Ix, joint fit")),
            "mu_joint_sigma": ((), joint.mu_sigma, _a("1", "1-sigma of mu_joint")),
            "kappa_joint": ((), joint.kappa, _a("1", "Iz/Ix, joint fit")),
            "kappa_joint_sigma": ((), joint.kappa_sigma, _a("1", "1-sigma of kappa_joint")),
            "omega_joint": (
                ("interval", "axis"),
                joint.omega,
                _a("deg/s", "body rate at t0, joint fit"),
            ),
            "omega_joint_sigma": (
                ("interval", "axis"),
                joint.omega_sigma,
                _a("deg/s", "1-sigma of omega_joint"),
            ),
            "delta_S_joint": ("interval", joint.delta_S, _a("deg", "delta_S, joint fit")),
        },
        coords={**_index(n), "axis": AXES},
    )


def results_dataset(results, *, model, telemetry, seed, sizes, joint=None):
    """The Dataset of :func:`aocs_lib.telemetry.reconstruct`: every group, and provenance.

    Parameters
    ----------
    results : sequence of IntervalResult (one model, interval order)
    model : str
    telemetry : xarray.Dataset the intervals were cut from (its source attrs are kept)
    seed : int
    sizes : aocs_lib.profiles.ReconstructSizes
    joint : JointFit, optional
    """
    fits = [r.fit for r in results]
    precessions = [r.precession for r in results]
    satellite = telemetry.attrs.get("satellite", "")
    parts = [
        interval_variables([f.data for f in fits]),
        fit_variables(fits),
        p2_form_variables(fits),
        xr.Dataset(
            {
                "interval_wall_s": (
                    "interval",
                    [r.wall_s for r in results],
                    _a("s", "wall time of the interval"),
                )
            },
            coords=_index(len(results)),
        ),
        precession_variables(precessions),
        series_variables(fits, precessions),
        magnetometer_variables([r.magnetometer for r in results]),
    ]
    if joint is not None:
        parts.append(joint_variables(joint))
    ds = xr.merge(parts, join="exact", combine_attrs="drop_conflicts")
    scenario = json.dumps(
        {
            "model": model,
            "intervals": [[f.data.start.isoformat(), f.data.duration_s] for f in fits],
            "tles": [list(f.data.tle.lines) for f in fits],
        }
    )
    ds.attrs.update(
        provenance(
            seed=seed,
            data_source=telemetry.attrs.get("data_source", "unknown"),
            model=model,
            frames_source=telemetry.attrs.get("source", ""),
            frame_counts=telemetry.attrs.get("frame_counts", ""),
            de_settings=json.dumps(
                {"F": DE_MUTATION, "CR": DE_RECOMBINATION, **dataclasses.asdict(sizes)}
            ),
            sampler=(
                f"scipy.optimize.differential_evolution (F={DE_MUTATION}, "
                f"CR={DE_RECOMBINATION}), Latin hypercube"
            ),
            scenario=scenario,
            scenario_digest=hashlib.sha256(scenario.encode()).hexdigest()[:16],
            title=f"{satellite} rotation reconstruction ({model})".strip(),
            satellite=satellite or None,
            # the method's source (the model, J, sigma_J, delta_S); its printed values
            # are in aocs_lib.papers.p2
            references="P2: Belokonov & Lomaka 2023, DOI 10.31857/S0002338823020051",
        )
    )
    if joint is not None:
        ds.attrs["joint_fit_wall_s"] = joint.wall_s
    return ds
