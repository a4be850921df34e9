"""Figures and tables of a telemetry reconstruction (:func:`aocs_lib.telemetry.reconstruct`).

Each figure shows one thing of the Dataset, titled for what it shows; which paper
figure it reproduces is the paper module's business (``aocs_lib.papers.p2.FIGURES``,
P2 figs. 4-11), as are P2's table layouts (``aocs_lib.papers.p2.table1`` ...).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

__all__ = [
    "frame_counts",
    "truth_table",
    "gyro_rates",
    "sun_fit",
    "momentum_sphere",
    "hodographs",
    "combine_models",
]


def frame_counts(telemetry):
    """Counts per outcome (decoded, duplicate, message, broken, and the broken reasons)."""
    import json

    c = json.loads(telemetry.attrs["frame_counts"])
    row = {k: c[k] for k in ("receptions", "decoded", "duplicate", "message", "broken")}
    row.update({f"broken: {k}": v for k, v in c["broken_reasons"].items()})
    return pd.Series(row, name="frames")


def _fmt_vec(v, nd=3):
    return "[" + " ".join(f"{x:.{nd}f}" for x in v) + "]"


def truth_table(rows):
    """:func:`aocs_lib.telemetry.synthetic.compare_with_truth` rows as a DataFrame."""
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


def gyro_rates(telemetry, start, duration_s, ax=None, title="body rate telemetry"):
    """Gyro rates over an interval (P2 fig. 4 for P2's interval 1).

    Raises
    ------
    ValueError
        For telemetry without a gyro (a table gives none).
    """
    if "gyro" not in telemetry:
        raise ValueError("telemetry has no 'gyro' variable (frames of a satellite with a gyro)")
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
    ax.set_title(title)
    return ax.figure


def sun_fit(ds, i, ds_other=None, label="", other_label="", title=None):
    """Measured and modelled Sun components of interval ``i`` (0-based) against vector
    number, gaps cut (P2 figs. 5-9)."""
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
    fig.suptitle(title or f"interval {i + 1}: Sun vector in body axes")
    return fig


def momentum_sphere(ds, title="angular momentum K (thin) and Sun (thick), GCRS"):
    """K (thin) and the Sun (thick) per interval on the unit sphere, inertial axes
    (P2 fig. 10)."""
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
    ax.set_title(title)
    return fig


def hodographs(ds, title="body Y axis (blue) and Sun (orange) in O2"):
    """Hodograph of body Y (spiral) and the Sun (smooth) in O2, per interval (P2 fig. 11)."""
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
    fig.suptitle(title)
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
    attrs["title"] = (
        f"{ds_euler.attrs.get('satellite', '')} rotation reconstruction "
        "(constant-omega and Euler models)"
    ).strip()
    both.attrs = attrs
    return both
