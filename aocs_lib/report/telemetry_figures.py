"""Tables and figures of the BugSat-1 study (P2 tables 1, 3, 4; figures 4-11), ours beside P2's."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.telemetry.reconstruct import p2_reference

__all__ = [
    "frame_counts",
    "table1",
    "table3",
    "table4",
    "truth_table",
    "fig4_gyro",
    "fig_sun_fit",
    "fig10_sphere",
    "fig11_hodographs",
    "combine_models",
]


def frame_counts(telemetry):
    """Counts per outcome (decoded, duplicate, message, broken, and the broken reasons)."""
    import json

    c = json.loads(telemetry.attrs["frame_counts"])
    row = {k: c[k] for k in ("receptions", "decoded", "duplicate", "message", "broken")}
    row.update({f"broken: {k}": v for k, v in c["broken_reasons"].items()})
    return pd.Series(row, name="frames")


def table1(ds):
    """P2 table 1: start, length, number of vectors - ours beside P2's."""
    ref = p2_reference()["table1"] if "p2_n_vectors" in ds else None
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


def truth_table(rows):
    """:func:`pipeline.compare_with_truth` rows as a DataFrame."""
    out = []
    for r in rows:
        d = {
            "interval": r["interval"],
            "omega err [deg/s]": _fmt_vec(r["omega_err"], 4),
            "omega err / sigma": _fmt_vec(r["omega_z"], 1),
            "max |omega err|": float(np.abs(r["omega_err"]).max()),
            "max |z|": float(np.abs(r["omega_z"]).max()),
            "err vs true mean rate": _fmt_vec(r["omega_err_vs_mean"], 4),
            "S_B(t0) err [deg]": round(r["sun_body_err_deg"], 2),
            "epsilon err [deg]": round(r["epsilon_err"], 2),
            "truth P2 form ok": r["p2_reachable_true"],
        }
        if "mu_err" in r:
            d["mu err"] = round(r["mu_err"], 4)
        if "attitude_err_full_deg" in r:
            d["full attitude err [deg]"] = round(r["attitude_err_full_deg"], 2)
        out.append(d)
    return pd.DataFrame(out).set_index("interval")


def fig4_gyro(telemetry, start, duration_s, ax=None):
    """P2 fig. 4: gyro rates over an interval."""
    import matplotlib.pyplot as plt

    ax = ax or plt.subplots(figsize=(8, 3))[1]
    lo = np.datetime64(
        pd.Timestamp(start).tz_localize(None) if pd.Timestamp(start).tzinfo else start, "ns"
    )
    sel = telemetry.sel(time=slice(lo, lo + np.timedelta64(int(duration_s), "s")))
    t = (sel.time.values - lo) / np.timedelta64(1, "s")
    for j, a in enumerate("xyz"):
        ax.plot(t, sel.gyro.values[:, j], ".", ms=3, label=f"omega_{a}")
    ax.set_xlabel("time since interval start [s]")
    ax.set_ylabel("gyro [deg/s]")
    ax.legend(ncol=3)
    ax.set_title("Fig. 4: body rate telemetry, interval 1")
    return ax.figure


def fig_sun_fit(ds, i, ds_other=None, label="", other_label=""):
    """P2 figs. 5-9: measured and modelled Sun components against vector number (gaps cut)."""
    import matplotlib.pyplot as plt

    n = int(ds.n_vectors.values[i])
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    k = np.arange(n)
    for j, a in enumerate("xyz"):
        ax = axes[j]
        ax.plot(k, ds.sun_meas.values[i, :n, j], "k.", ms=4, label="measured")
        ax.plot(k, ds.sun_model.values[i, :n, j], "-", lw=1, label=label or "model")
        if ds_other is not None:
            ax.plot(k, ds_other.sun_model.values[i, :n, j], "--", lw=1, label=other_label)
        ax.set_ylabel(f"S_{a}")
    axes[0].legend(ncol=3, fontsize=8)
    axes[-1].set_xlabel("vector number (gaps between passes cut)")
    fig.suptitle(f"Fig. {5 + i}: interval {i + 1}, Sun vector in body axes")
    return fig


def fig10_sphere(ds):
    """P2 fig. 10: K (thin) and the Sun (thick) per interval on the unit sphere, inertial axes."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    u, v = np.mgrid[0 : 2 * np.pi : 30j, 0 : np.pi : 15j]
    ax.plot_wireframe(np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v), color="0.85", lw=0.5)
    for i in range(ds.sizes["interval"]):
        K = ds.K_inertial.values[i]
        S = ds.sun_inertial_t0.values[i]
        c = f"C{i}"
        ax.quiver(0, 0, 0, *K, color=c, lw=1, arrow_length_ratio=0.08)
        ax.quiver(0, 0, 0, *S, color=c, lw=3, arrow_length_ratio=0.08)
        ax.text(*(1.1 * K), f"K{i + 1}", color=c)
    ax.set_box_aspect((1, 1, 1))
    ax.set_title("Fig. 10: angular momentum K (thin) and Sun (thick), GCRS")
    return fig


def fig11_hodographs(ds):
    """P2 fig. 11: hodograph of body Y (spiral) and the Sun (smooth) in O2, per interval."""
    import matplotlib.pyplot as plt

    n = ds.sizes["interval"]
    fig = plt.figure(figsize=(3.2 * n, 3.4))
    for i in range(n):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        y = ds.y_axis_O2.values[i]
        s = ds.sun_O2.values[i]
        ax.plot(*y.T, lw=0.6)
        ax.plot(*s.T, lw=2, color="orange")
        ax.set_title(f"interval {i + 1}", fontsize=9)
        ax.set_xlabel("Xo")
        ax.set_ylabel("Yo")
        ax.set_zlabel("Zo")
        ax.set(xlim=(-1, 1), ylim=(-1, 1), zlim=(-1, 1))
        ax.set_box_aspect((1, 1, 1))
    fig.suptitle("Fig. 11: body Y axis (blue) and Sun (orange) in O2")
    return fig


def combine_models(ds_const, ds_euler):
    """One Dataset with a ``model`` dimension (a variable one model lacks is NaN there)."""
    both = xr.concat(
        [ds_const, ds_euler],
        dim=pd.Index(["constant_omega", "euler"], name="model"),
        join="outer",
        data_vars="all",
        coords="minimal",
        compat="override",
        combine_attrs="override",
    )
    both["model"].attrs["long_name"] = "rotation model"
    # provenance of the later run; the per-model settings and times kept under their names
    attrs = dict(ds_euler.attrs)
    for key in ("model", "de_settings", "scenario", "created", "git_revision"):
        attrs.pop(key, None)
        for name, d in (("constant_omega", ds_const), ("euler", ds_euler)):
            if key in d.attrs:
                attrs[f"{key}_{name}"] = d.attrs[key]
    attrs["created"] = ds_euler.attrs.get("created", "")
    attrs["git_revision"] = ds_euler.attrs.get("git_revision", "unknown")
    attrs["models"] = "constant_omega, euler"
    attrs["title"] = "BugSat-1 rotation reconstruction (constant-omega and Euler models)"
    both.attrs = attrs
    return both
