"""P2 — I. V. Belokonov, I. A. Lomaka, *Post-flight reconstruction of the rotational
motion of a small spacecraft from sun-sensor telemetry*, J. Computer and Systems Sciences
Int. 2023 (DOI 10.31857/S0002338823020051).

Everything of this paper that the workbench compares with lives here: its printed
values (:func:`reference`), its measurement intervals (:data:`INTERVALS`, table 1),
the labels of the tables and figures notebook 05 reproduces (:data:`TABLES`,
:data:`FIGURES`), P2's values attached to a reconstruction (:func:`with_reference`)
and the layouts of tables 1, 3 and 4 with ours beside P2's (:func:`table1`,
:func:`table3`, :func:`table4`). The telemetry library (:mod:`aocs_lib.telemetry`)
knows no paper: the notebook passes P2's intervals to ``reconstruct`` and applies
:func:`with_reference` to what comes back::

    from aocs_lib.papers import p2
    from aocs_lib.telemetry import reconstruct

    ds = p2.with_reference(reconstruct(frames, tles, p2.intervals(), model="euler"))
    p2.table4(ds)
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from aocs_lib.display import number, vector, with_error
from aocs_lib.papers import printed_values

__all__ = [
    "FIGURES",
    "INTERVALS",
    "TABLES",
    "intervals",
    "is_p2_intervals",
    "precession_rate_candidates",
    "reference",
    "table1",
    "table2",
    "table3",
    "table4",
    "with_reference",
]


def reference() -> dict:
    """P2's printed values (tables 1-4, the summary of its conclusions)."""
    return printed_values("P2")


#: P2 table 1: (start UTC, duration [s], number of Sun vectors) of the five intervals
INTERVALS = tuple((r["start_utc"], r["duration_s"], r["n_vectors"]) for r in reference()["table1"])

#: P2's tables that notebook 05 reproduces, and what each holds
TABLES = {
    "P2 table 1": "measurement intervals: start, length, number of Sun vectors",
    "P2 table 2": "search domain of the fit and the differential-evolution settings",
    "P2 table 3": "fitted omega(t0), psi, alpha with errors, sigma_J, delta_S",
    "P2 table 4": "precession: cone half-angle, rate, angle K-Sun, inertia ratio mu",
}

#: P2's figures that notebook 05 reproduces, and what each shows
FIGURES = {
    "P2 fig. 4": "gyro telemetry over interval 1",
    **{f"P2 fig. {5 + i}": f"measured and modelled Sun vector, interval {i + 1}" for i in range(5)},
    "P2 fig. 10": "angular momentum K and the Sun on the unit sphere",
    "P2 fig. 11": "hodographs of body Y and the Sun in the orbital frame O₂ (Xo, Yo, Zo)",
}


def intervals() -> list:
    """P2 table 1 as ``reconstruct`` takes it: ``[(start_utc, duration_s), ...]``."""
    return [(start, float(duration)) for start, duration, _ in INTERVALS]


def is_p2_intervals(ds) -> bool:
    """Does the reconstruction ``ds`` cover exactly P2 table 1's intervals (starts to the
    second, lengths within 1 s)?"""
    if "start" not in ds.coords or ds.sizes.get("interval") != len(INTERVALS):
        return False
    want = np.array([np.datetime64(s.replace("Z", ""), "ns") for s, _, _ in INTERVALS])
    starts_ok = np.all(np.abs((ds["start"].values - want) / np.timedelta64(1, "s")) < 1.0)
    durations_ok = np.all(np.abs(ds["duration_s"].values - [d for _, d, _ in INTERVALS]) < 1.0)
    return bool(starts_ok and durations_ok)


def _a(units, long_name):
    return {"units": units, "long_name": long_name}


def with_reference(ds):
    """A copy of a reconstruction over P2's intervals with P2's printed values attached.

    Adds ``p2_omega``, ``p2_omega_sigma``, ``p2_psi`` ... (table 3), ``p2_alpha_k``,
    ``p2_precession_rate``, ``p2_epsilon``, ``p2_mu_mean``, ``p2_mu_sigma`` (table 4),
    ``p2_n_vectors`` (table 1); the attrs ``paper_label`` / ``paper_value`` on our
    variables that P2 prints (the report compares them; P2's precession rate goes on
    ``precession_rate_p2_definition``, the rate computed P2's way, when present); and
    the Dataset attr ``p2_reference`` (tables 3-4 and the summary, JSON).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`aocs_lib.telemetry.reconstruct` with ``intervals()``.

    Raises
    ------
    ValueError
        When ``ds`` does not cover P2 table 1's intervals: P2's numbers belong to them.
    """
    if not is_p2_intervals(ds):
        got = [str(s)[:19] for s in ds["start"].values] if "start" in ds.coords else "none"
        raise ValueError(
            f"reconstruction intervals {got} are not P2 table 1's "
            f"{[s for s, _, _ in INTERVALS]}; P2's values are attached only to those"
        )
    ds = ds.copy()
    ref = reference()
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
    n_vectors = [n for _, _, n in INTERVALS]
    refs = {
        "n_vectors": ("P2 table 1", n_vectors),
        "omega": ("P2 table 3", np.array([r["omega_deg_s"] for r in t3]).ravel().tolist()),
        "omega_norm": ("P2 table 3", [r["omega_norm_deg_s"] for r in t3]),
        "psi": ("P2 table 3", [r["psi_deg"] for r in t3]),
        "alpha": ("P2 table 3", [r["alpha_deg"] for r in t3]),
        "sigma_J": ("P2 table 3", [r["sigma_J"] for r in t3]),
        "delta_S": ("P2 table 3", [r["delta_S_deg"] for r in t3]),
        "alpha_k": ("P2 table 4", [r["alpha_k_deg"] for r in t4]),
        # P2's rate is |omega| (precession_rate_candidates); ours (rate of Y about K) is
        # another quantity, so P2's print goes beside the one computed P2's way
        "precession_rate_p2_definition"
        if "precession_rate_p2_definition" in ds
        else "precession_rate": ("P2 table 4", [r["precession_rate_deg_s"] for r in t4]),
        "epsilon": ("P2 table 4", [r["epsilon_deg"] for r in t4]),
        # P2's mu is compared with the fitted mu where there is one (Euler model)
        "mu" if "mu" in ds else "mu_p2_formula": ("P2 table 4", [r["mu_mean"] for r in t4]),
    }
    for name, (label, value) in refs.items():
        ds[name].attrs["paper_label"] = label
        ds[name].attrs["paper_value"] = np.asarray(value, dtype=float)
    ds["p2_n_vectors"] = ("interval", n_vectors, _a("1", "P2 table 1 vectors"))
    ds.attrs["p2_reference"] = json.dumps({"table3": t3, "table4": t4, "summary": ref["summary"]})
    return ds


# --------------------------------------------------------------------------- tables


def precession_rate_candidates() -> pd.DataFrame:
    """Candidate definitions of P2's precession rate on P2's own printed inputs.

    P2 table 4 prints a "precession rate" (1.77-2.0 deg/s) beside a cone half-angle
    alpha_k and mu = 1 - (omega_n/omega_y) ctg alpha_k, without a formula. Each column
    evaluates one candidate on P2's table-3 omega (``omega_n = sqrt(omega_x^2 +
    omega_z^2)``) and table-4 alpha_k, mu; the first column is P2's print:

    * ``|omega|`` (table 3 as printed, and from the rounded components): the rate of
      body Y about its cone axis under P2's constant-omega model - P2's definition
      (:func:`aocs_lib.telemetry.precession.precession_rate_p2_definition`);
    * ``omega_y / cos alpha_k``: the same rigid rotation (phi' = 0 in P2 fig. 12)
      with P2's alpha_k;
    * ``omega_y``;
    * ``omega_n / sin alpha_k``: P2 fig. 12, ``omega = psi' K + phi' Y``, with P2's alpha_k;
    * ``|K|/Ix = sqrt(omega_n^2 + ((1 + mu) omega_y)^2)``: regular precession of an
      axisymmetric body with P2's mu (our rate's formula,
      :func:`aocs_lib.telemetry.precession.precession_rate_regular`).

    The candidates that need the orbit (rate relative to O2, the rate of P2's angle
    psi) are compared in ``docs/bugsat1.md``.
    """
    from aocs_lib.telemetry.precession import (
        precession_rate_p2_definition,
        precession_rate_regular,
    )

    ref = reference()
    w = np.array([r["omega_deg_s"] for r in ref["table3"]])
    wn, wy = np.hypot(w[:, 0], w[:, 2]), w[:, 1]
    ak = np.radians([r["alpha_k_deg"] for r in ref["table4"]])
    mu = np.array([r["mu_mean"] for r in ref["table4"]])
    return pd.DataFrame(
        {
            "P2 rate (table 4)": [r["precession_rate_deg_s"] for r in ref["table4"]],
            "|omega| (table 3)": [r["omega_norm_deg_s"] for r in ref["table3"]],
            "|omega| of the printed components": precession_rate_p2_definition(w),
            "omega_y / cos alpha_k": wy / np.cos(ak),
            "omega_y": wy,
            "omega_n / sin alpha_k": wn / np.sin(ak),
            "sqrt(omega_n^2 + ((1 + mu) omega_y)^2)": precession_rate_regular(wn, wy, mu),
        },
        index=pd.Index(np.arange(1, len(w) + 1), name="interval"),
    )


def table2(sizes="paper") -> pd.DataFrame:
    """P2 table 2 (search domain of the fit) and P2's DE settings beside ours.

    Ours are read from where the fit defines them: the bounds
    :data:`aocs_lib.telemetry.fit.DEFAULT_BOUNDS` (P2's phi(t0) = 0 form) and
    :data:`~aocs_lib.telemetry.fit.SUN_GAUGE_BOUNDS` (the constant-omega fit that
    reaches every observable attitude), :func:`~aocs_lib.telemetry.fit.euler_bounds`
    (the Euler fit, centred on the Sun-gauge solution), F and CR
    (:data:`~aocs_lib.telemetry.fit.DE_MUTATION`, ``DE_RECOMBINATION``), and the DE
    sizes of the profile.

    Parameters
    ----------
    sizes : str, Profile or ReconstructSizes
        The DE sizes shown (:func:`aocs_lib.telemetry.fit.reconstruct_sizes`).

    Returns
    -------
    DataFrame
        One row per parameter or setting, ranges as ``[min, max]``; columns P2's (the
        bounds of P2 table 2, F and CR from P2 §2), ours for P2's form, the Sun gauge
        and the Euler model. A dash where P2 states nothing or a model has no such
        parameter.
    """
    from aocs_lib.telemetry import fit as F

    t2 = reference()["table2"]
    sz = F.reconstruct_sizes(sizes)
    dash = "-"

    def rng(b):
        return f"[{b[0]:g}, {b[1]:g}]"

    # euler_bounds around a centre of zeros (beta at 90 deg, clear of its clip)
    centre = np.array([0.0, 0.0, 0.0, 90.0, 0.0])
    names = ("omega_x", "omega_y", "omega_z", "beta", "lam", "mu", "kappa")
    euler = dict(zip(names, F.euler_bounds(centre), strict=True))

    def around(name, fitted):
        lo, hi = euler[name]
        return f"{fitted} +- {(hi - lo) / 2:g}"

    rows = {}
    for axis in "xyz":
        k = f"omega_{axis}"
        rows[f"omega_{axis}(t0) [deg/s]"] = (
            rng(t2["omega_deg_s"]),
            rng(F.DEFAULT_BOUNDS[k]),
            rng(F.SUN_GAUGE_BOUNDS[k]),
            around(k, "Sun-gauge value"),
        )
    rows["psi(t0) [deg]"] = (rng(t2["psi_deg"]), rng(F.DEFAULT_BOUNDS["psi"]), dash, dash)
    rows["alpha(t0) [deg]"] = (rng(t2["alpha_deg"]), rng(F.DEFAULT_BOUNDS["alpha"]), dash, dash)
    for k, label in (("beta", "beta(t0) [deg]"), ("lam", "lam(t0) [deg]")):
        rows[label] = (dash, dash, rng(F.SUN_GAUGE_BOUNDS[k]), around(k, "Sun-gauge value"))
    for k in ("mu", "kappa"):
        rows[f"{k} [1]"] = (dash, dash, dash, rng(euler[k]))
    rows["DE F (mutation)"] = (f"{t2['de_F']:g}", *[f"{F.DE_MUTATION:g}"] * 3)
    rows["DE CR (recombination; P2's P)"] = (
        f"{t2['de_CR']:g}",
        *[f"{F.DE_RECOMBINATION:g}"] * 3,
    )
    c, e = sz.constant, sz.euler
    rows["DE popsize (x parameters)"] = (dash, c.popsize, c.popsize, e.popsize)
    rows["DE generations (max)"] = (dash, c.maxiter, c.maxiter, e.maxiter)
    rows["DE independent runs"] = (dash, c.n_starts, c.n_starts, e.n_starts)
    rows["local polish"] = (dash, *["least squares (TRF) in the bounds"] * 3)
    cols = [
        "P2",
        "ours: P2 form (constant omega)",
        "ours: Sun gauge (constant omega)",
        "ours: Euler",
    ]
    df = pd.DataFrame.from_dict(rows, orient="index", columns=cols).astype(str)
    df.index.name = "parameter"
    return df


def table1(ds):
    """P2 table 1: start, length, number of vectors - ours beside P2's (when attached)."""
    ref = reference()["table1"] if "p2_n_vectors" in ds else None
    df = pd.DataFrame(
        {
            "start (UTC)": pd.to_datetime(ds.start.values),
            "duration [s]": ds.duration_s.values,
            "vectors (ours)": ds.n_vectors.values,
        },
        index=pd.Index(ds.interval.values, name="interval"),
    )
    if ref:
        df["duration [s] (P2)"] = [r["duration_s"] for r in ref]
        df["vectors (P2)"] = [r["n_vectors"] for r in ref]
    return df


def _fmt_vec(v, nd=3):
    return "[" + " ".join(f"{x:.{nd}f}" for x in v) + "]"


def table3(ds):
    """P2 table 3 for one model: ``|omega|``, omega, delta omega, psi, alpha, sigma_J, delta_S."""
    rows = []
    for i in range(ds.sizes["interval"]):
        r = {
            "|omega| [deg/s]": f"{ds.omega_norm.values[i]:.3f}",
            "omega(t0) [deg/s]": _fmt_vec(ds.omega.values[i]),
            "d omega x1e-3 [deg/s]": _fmt_vec(ds.omega_sigma.values[i] * 1e3, 1),
            "psi [deg]": f"{ds.psi.values[i]:.0f}",
            "d psi": f"{ds.psi_sigma.values[i]:.1f}",
            "alpha [deg]": f"{ds.alpha.values[i]:.0f}",
            "d alpha": f"{ds.alpha_sigma.values[i]:.1f}",
            "sigma_J": f"{ds.sigma_J.values[i]:.3f}",
            "delta_S [deg]": f"{ds.delta_S.values[i]:.2f}",
            "P2 form ok": bool(ds.alpha_range_ok.values[i]),
        }
        if "mu" in ds:
            r["mu (fit)"] = f"{ds.mu.values[i]:.3f} +- {ds.mu_sigma.values[i]:.3f}"
        if "p2_omega" in ds:
            r["P2 omega(t0)"] = _fmt_vec(ds.p2_omega.values[i])
            r["P2 psi/alpha"] = f"{ds.p2_psi.values[i]:.0f} / {ds.p2_alpha.values[i]:.0f}"
            r["P2 sigma_J / delta_S"] = (
                f"{ds.p2_sigma_J.values[i]:.2f} / {ds.p2_delta_S.values[i]:.1f}"
            )
        rows.append(r)
    return pd.DataFrame(rows, index=pd.Index(ds.interval.values, name="interval"))


def table4(ds):
    """P2 table 4: alpha_k, precession rate, epsilon, mu mean and sigma - ours beside P2's.

    Two precession rates: ours, the inertial rate of body Y about K
    (``precession_rate``), and P2's definition ``|omega|`` (``precession_rate_p2_definition``,
    see :func:`precession_rate_candidates`), with P2's printed rate beside the latter.
    """
    cols = {
        "alpha_k [deg]": ds.alpha_k.values.round(2),
        "rate of Y about K, ours [deg/s]": ds.precession_rate.values.round(3),
    }
    if "precession_rate_p2_definition" in ds:
        cols["rate, P2's definition |omega| [deg/s]"] = (
            ds.precession_rate_p2_definition.values.round(3)
        )
    if "p2_precession_rate" in ds:
        cols["P2 rate"] = ds.p2_precession_rate.values
    cols |= {
        "epsilon [deg]": ds.epsilon.values.round(1),
        "mu, P2 formula (mean)": ds.mu_p2_formula.values.round(3),
        "mu, P2 formula (sigma)": ds.mu_p2_formula_sigma.values.round(3),
        "mu = (w_n/w_y)ctg(alpha_k) - 1": ds.mu_precession.values.round(3),
    }
    df = pd.DataFrame(cols, index=pd.Index(ds.interval.values, name="interval"))
    if "mu" in ds:
        df["mu (Euler fit)"] = ds.mu.values.round(3)
        df["mu sigma (Euler fit)"] = ds.mu_sigma.values.round(3)
    if "p2_alpha_k" in ds:
        df["P2 alpha_k"] = ds.p2_alpha_k.values
        df["P2 epsilon"] = ds.p2_epsilon.values
        df["P2 mu"] = ds.p2_mu_mean.values
        df["P2 sigma_mu"] = ds.p2_mu_sigma.values
    return df


# ------------------------------------------------------------------ the report's tables

#: P2's figures the workbench does not reproduce, and why (the report says so)
NOT_REPRODUCED = {
    "P2 figs. 1–3": "a photograph of BugSat-1 and drawings of its body and orbital frames: "
    "nothing to compute (the frames are written out in docs/conventions.md §1)",
}

#: what a reader should know beside each of P2's tables in the report
NOTES = {
    "P2 table 1": "Our intervals are P2's (start and length as printed); the number of Sun "
    "vectors is what the frames give inside each interval.",
    "P2 table 2": "The bounds of the search as P2 prints them, and the differential "
    "evolution's settings; ours are the bounds the fit uses (aocs_lib.telemetry.fit). Beyond "
    "P2 the Euler model fits the inertia ratios inside bounds around the P2-form solution.",
    "P2 table 3": "P2's model (ω constant in body axes) is the like-for-like column. Errors "
    "are ± one standard deviation from the Gauss–Newton covariance σ_J² (GᵀG)⁻¹: P2's eq. "
    "(1.3) prints σ_J² (∂J/∂b)⁻¹, undefined at the optimum. A row whose interval has no "
    "φ(t₀) = 0 solution with α in [0°, 90°] is marked †: its P2-form numbers are not a fit. "
    "ψ differences are wrapped to ±180°.",
    "P2 table 4": "Ours from the Euler model (beyond P2), which fits μ directly; P2 takes μ "
    "from its formula μ = 1 − (ω_n/ω_y) ctg α_k, whose sign is that of −μ for I_x = I_z. "
    "P2's precession rate is the body rate |ω| = √(ω_x² + ω_y² + ω_z²) of its table 3 (the "
    "rate at which Y circles ω in the body frame; on P2's printed ω it matches P2's rate to "
    "0.01 °/s in four intervals of five, docs/fidelity.md), compared like for like; beside "
    "it the rate of body Y about the angular momentum K in inertial space, |K|/I_x = "
    "√(ω_n² + ((1 + μ) ω_y)²), about (1 + μ) times the body rate.",
}


def _pm(value, sigma=None) -> str:
    """``value ± sigma`` for the report, by :func:`aocs_lib.display.with_error`."""
    if value is None or not np.all(np.isfinite(value)):
        return ""
    return with_error(float(value), sigma)


def _vec(v, sign=False) -> str:
    """A vector ``(a, b, c)`` by :func:`aocs_lib.display.vector`."""
    return vector(np.asarray(v, dtype=float), sign=sign)


def _by_model(ds):
    """``{model: Dataset}`` of a stored reconstruction (``model`` dimension or one run)."""
    if "model" in ds.dims:
        return {str(m): ds.sel(model=m) for m in ds["model"].values}
    return {str(ds.attrs.get("model", "constant_omega")): ds}


def _diff(ours, printed, angle=False) -> str:
    """``ours - printed`` signed, in the column's unit; an angle's wrapped to (-180, 180]."""
    if not (np.isfinite(ours) and np.isfinite(printed)):
        return ""
    d = ours - printed
    if angle:
        d = -((-d + 180.0) % 360.0 - 180.0)
    return number(d + 0.0, sign=True)


def report_tables(results_dir) -> list:
    """P2 tables 1-4 laid out as P2 prints them, ours beside P2's, from ``bugsat1.nc`` in
    ``results_dir`` (table 2, the search ranges, from the fit's own bounds).

    Rows are P2's intervals; each of P2's columns becomes a group ``P2 | ours | ours − P2``
    in the column's unit (vectors as vectors, errors as ``±``); the constant-ω model is
    P2's and the like-for-like column, the Euler model is shown beside it (beyond P2).
    """
    from pathlib import Path

    from aocs_lib.io import open_netcdf
    from aocs_lib.papers import LaidTable

    tables = [LaidTable("P2 table 2", "the search: bounds and settings", _table2(),
                        NOTES["P2 table 2"])]
    path = Path(results_dir) / "bugsat1.nc"
    if not path.is_file():
        return tables
    with open_netcdf(path) as stored:
        models = {k: v.load() for k, v in _by_model(stored).items()}
    const = models.get("constant_omega", next(iter(models.values())))
    euler = models.get("euler")
    kind = str(const.attrs.get("data_source", "unknown"))
    data_note = (
        " Ours are from the SYNTHETIC frame set (a documented truth, not BugSat-1's flight): "
        "a difference from P2 measures that truth against the flight, not the method."
        if kind == "synthetic"
        else ""
    )
    ref = reference()
    src = ("bugsat1.nc",)
    tables.append(LaidTable("P2 table 1", f"the measurement intervals ({kind} data)",
                            _table1(const, ref["table1"]), NOTES["P2 table 1"] + data_note, src))
    tables.append(LaidTable("P2 table 3", f"the fitted rotation at t₀ ({kind} data)",
                            _table3(const, euler, ref["table3"]),
                            NOTES["P2 table 3"] + data_note, src))
    if euler is not None:
        tables.append(LaidTable("P2 table 4", f"regular precession and μ ({kind} data)",
                                _table4(euler, ref["table4"]), NOTES["P2 table 4"] + data_note,
                                src))
    return tables


def _group_frame(rows: dict) -> pd.DataFrame:
    """``{interval: {(column, sub): value}}`` -> DataFrame with a column MultiIndex."""
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.columns = pd.MultiIndex.from_tuples(frame.columns)
    frame.index.name = ""
    return frame


def _table1(ds, printed) -> pd.DataFrame:
    rows = {}
    for i, p in enumerate(printed):
        start = pd.Timestamp(ds["start"].values[i]).strftime("%Y-%m-%d %H:%M:%S")
        dur, n = float(ds["duration_s"].values[i]), float(ds["n_vectors"].values[i])
        rows[f"interval {i + 1}"] = {
            ("start (UTC)", "P2"): p["start_utc"].replace("T", " ").rstrip("Z"),
            ("start (UTC)", "ours"): start,
            ("length [s]", "P2"): float(p["duration_s"]),
            ("length [s]", "ours"): dur,
            ("length [s]", "ours − P2"): dur - float(p["duration_s"]),
            ("Sun vectors [1]", "P2"): float(p["n_vectors"]),
            ("Sun vectors [1]", "ours"): n,
            ("Sun vectors [1]", "ours − P2"): n - float(p["n_vectors"]),
        }
    return _group_frame(rows)


def _table2() -> pd.DataFrame:
    """Table 2 as the report lays it out: P2's rows of :func:`table2` and ours for P2's
    form (the three rates share one row; their bounds are the same)."""
    full = table2()
    rows = {
        "ω_x, ω_y, ω_z [deg/s]": "omega_x(t0) [deg/s]",
        "ψ(t₀) [deg]": "psi(t0) [deg]",
        "α(t₀) [deg]": "alpha(t0) [deg]",
        "differential evolution F [1]": "DE F (mutation)",
        "differential evolution CR [1]": "DE CR (recombination; P2's P)",
    }
    laid = full.loc[list(rows.values()), ["P2", "ours: P2 form (constant omega)"]]
    laid.columns = ["P2", "ours"]
    laid.index = pd.Index(list(rows), name="")
    return laid


def _table3(ds, euler, printed) -> pd.DataFrame:
    rows = {}
    for i, p in enumerate(printed):
        w, ws = ds["omega"].values[i], ds["omega_sigma"].values[i]
        pw = np.asarray(p["omega_deg_s"], float)
        pws = np.asarray(p["domega_1e-3_deg_s"], float) * 1e-3
        ok = bool(ds["alpha_range_ok"].values[i]) if "alpha_range_ok" in ds else True
        r = {
            ("|ω| [deg/s]", "P2"): f"{p['omega_norm_deg_s']:g}",
            ("|ω| [deg/s]", "ours"): _pm(float(ds["omega_norm"].values[i])),
            ("|ω| [deg/s]", "ours − P2"): _diff(
                float(ds["omega_norm"].values[i]), p["omega_norm_deg_s"]
            ),
            ("ω(t₀) [deg/s]", "P2"): _vec(pw),
            ("ω(t₀) [deg/s]", "ours"): _vec(w),
            ("ω(t₀) [deg/s]", "ours − P2"): _vec(w - pw, sign=True),
            ("δω [10⁻³ deg/s]", "P2"): "(" + ", ".join(f"{x:g}" for x in pws * 1e3) + ")",
            ("δω [10⁻³ deg/s]", "ours"): _vec(ws * 1e3),
        }
        for col, key, sig, var, var_sig in (
            ("ψ(t₀) [deg]", "psi_deg", "dpsi_deg", "psi", "psi_sigma"),
            ("α(t₀) [deg]", "alpha_deg", "dalpha_deg", "alpha", "alpha_sigma"),
        ):
            o, os_ = float(ds[var].values[i]), float(ds[var_sig].values[i])
            r[(col, "P2")] = f"{float(p[key]):g} ± {float(p[sig]):g}"
            r[(col, "ours")] = _pm(o, os_) + ("" if ok else " †")
            r[(col, "ours − P2")] = _diff(o, float(p[key]), angle=col.startswith("ψ"))
        for col, key, var in (
            ("σ_J [1]", "sigma_J", "sigma_J"),
            ("δ_S [deg]", "delta_S_deg", "delta_S"),
        ):
            o = float(ds[var].values[i])
            r[(col, "P2")] = f"{float(p[key]):g}"
            r[(col, "ours")] = _pm(o)
            r[(col, "ours − P2")] = _diff(o, float(p[key]))
            if euler is not None:
                r[(col, "ours, Euler (beyond P2)")] = _pm(float(euler[var].values[i]))
        rows[f"interval {i + 1}"] = r
    return _group_frame(rows)


def _table4(ds, printed) -> pd.DataFrame:
    rows = {}
    for i, p in enumerate(printed):
        r = {}
        # P2's rate is |ω| (precession_rate_candidates): compared like for like; ours, the
        # inertial rate of Y about K, beside it
        rate = (
            "precession_rate_p2_definition"
            if "precession_rate_p2_definition" in ds
            else "precession_rate"
        )
        for col, key, var in (
            ("α_k [deg]", "alpha_k_deg", "alpha_k"),
            ("precession rate, P2's |ω| [deg/s]", "precession_rate_deg_s", rate),
            ("ε, angle K–Sun [deg]", "epsilon_deg", "epsilon"),
        ):
            o = float(ds[var].values[i])
            r[(col, "P2")] = f"{float(p[key]):g}"
            r[(col, "ours")] = _pm(o)
            r[(col, "ours − P2")] = _diff(o, float(p[key]))
            if var == rate and rate != "precession_rate":
                r[(col, "ours, Y about K")] = _pm(float(ds["precession_rate"].values[i]))
        mu = float(ds["mu"].values[i]) if "mu" in ds else float(ds["mu_p2_formula"].values[i])
        mu_s = ds["mu_sigma"].values[i] if "mu_sigma" in ds else ds["mu_p2_formula_sigma"].values[i]
        r[("μ [1]", "P2")] = _pm(float(p["mu_mean"]), float(p["mu_sigma"]))
        r[("μ [1]", "ours")] = _pm(mu, float(mu_s))
        r[("μ [1]", "ours − P2")] = _diff(mu, float(p["mu_mean"]))
        rows[f"interval {i + 1}"] = r
    return _group_frame(rows)
