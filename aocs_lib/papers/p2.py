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

from aocs_lib.papers import printed_values

__all__ = [
    "FIGURES",
    "INTERVALS",
    "TABLES",
    "intervals",
    "is_p2_intervals",
    "reference",
    "table1",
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
    variables that P2 prints (the report compares them); and the Dataset attr
    ``p2_reference`` (tables 3-4 and the summary, JSON).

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
        "precession_rate": ("P2 table 4", [r["precession_rate_deg_s"] for r in t4]),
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
    """P2 table 3 for one model: |omega|, omega, delta omega, psi, alpha, sigma_J, delta_S."""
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
    """P2 table 4: alpha_k, precession rate, epsilon, mu mean and sigma - ours beside P2's."""
    df = pd.DataFrame(
        {
            "alpha_k [deg]": ds.alpha_k.values.round(2),
            "precession rate [deg/s]": ds.precession_rate.values.round(3),
            "epsilon [deg]": ds.epsilon.values.round(1),
            "mu, P2 formula (mean)": ds.mu_p2_formula.values.round(3),
            "mu, P2 formula (sigma)": ds.mu_p2_formula_sigma.values.round(3),
            "mu = (w_n/w_y)ctg(alpha_k) - 1": ds.mu_precession.values.round(3),
        },
        index=pd.Index(ds.interval.values, name="interval"),
    )
    if "mu" in ds:
        df["mu (Euler fit)"] = ds.mu.values.round(3)
        df["mu sigma (Euler fit)"] = ds.mu_sigma.values.round(3)
    if "p2_alpha_k" in ds:
        df["P2 alpha_k"] = ds.p2_alpha_k.values
        df["P2 rate"] = ds.p2_precession_rate.values
        df["P2 epsilon"] = ds.p2_epsilon.values
        df["P2 mu"] = ds.p2_mu_mean.values
        df["P2 sigma_mu"] = ds.p2_mu_sigma.values
    return df
