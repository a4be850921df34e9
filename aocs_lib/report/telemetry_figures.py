"""Figures and tables of a telemetry reconstruction (:func:`aocs_lib.telemetry.reconstruct`).

Each figure shows one thing of the Dataset, titled for what it shows; which paper
figure it reproduces is the paper module's business (``aocs_lib.papers.p2.FIGURES``,
P2 figs. 4-11), as are P2's table layouts (``aocs_lib.papers.p2.table1`` ...).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.telemetry.fit import UNITS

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


def _synthetic_mark(fig, *datasets) -> None:
    """Say on the figure itself, under everything, when the data are the synthetic set
    (``attrs["data_source"] == "synthetic"``), not flight data."""
    if any(getattr(d, "attrs", {}).get("data_source") == "synthetic" for d in datasets):
        fig.supxlabel(
            "SYNTHETIC data (generated from a documented truth), not flight telemetry",
            fontsize="small",
            color="tab:red",
        )


def gyro_rates(telemetry, start, duration_s, ax=None, title="body rate telemetry"):
    """Gyro rates over an interval (P2 fig. 4 for P2's interval 1).

    Returns a ``matplotlib.figure.Figure`` (no pyplot state: it displays once in a
    notebook); the synthetic set is marked as such on the figure.

    Raises
    ------
    ValueError
        For telemetry without a gyro (a table gives none).
    """
    if "gyro" not in telemetry:
        raise ValueError("telemetry has no 'gyro' variable (frames of a satellite with a gyro)")
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(8, 3.4), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    lo = np.datetime64(
        pd.Timestamp(start).tz_localize(None) if pd.Timestamp(start).tzinfo else start, "ns"
    )
    sel = telemetry.sel(time=slice(lo, lo + np.timedelta64(int(duration_s), "s")))
    t_min = (sel.time.values - lo) / np.timedelta64(1, "m")
    for j, a in enumerate("xyz"):
        ax.plot(t_min, sel.gyro.values[:, j], ".", ms=3, label=f"ω_{a}")
    ax.set_xlabel(f"time since {pd.Timestamp(lo):%Y-%m-%d %H:%M} UTC [min]")
    ax.set_ylabel("gyro rate, body axes [deg/s]")
    ax.set_xlim(0, float(duration_s) / 60.0)
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, loc="best", fontsize="small", markerscale=3)
    ax.set_title(title)
    _synthetic_mark(fig, telemetry)
    return fig


def sun_fit(ds, i, ds_other=None, label="", other_label="", title=None):
    """Measured and modelled Sun components of interval ``i`` (0-based) against vector
    number, gaps cut (P2 figs. 5-9)."""
    from matplotlib.figure import Figure

    n = int(ds.n_vectors.values[i])
    fig = Figure(figsize=(8, 6), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    k = np.arange(n)
    for j, a in enumerate("xyz"):
        ax = axes[j]
        ax.plot(k, ds.sun_meas.values[i, :n, j], "k.", ms=4, label="measured")
        ax.plot(k, ds.sun_model.values[i, :n, j], "-", lw=1, label=label or "model")
        if ds_other is not None:
            ax.plot(k, ds_other.sun_model.values[i, :n, j], "--", lw=1, label=other_label)
        ax.set_ylabel(f"S_{a} [1]")
        ax.set_ylim(-1.05, 1.05)
        ax.grid(alpha=0.3)
    # right of the panels: inside, it covered the measured points (below them is the
    # SYNTHETIC mark)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center",
               fontsize="small")
    axes[-1].set_xlabel("Sun vector number (gaps between passes cut)")
    fig.suptitle(title or f"interval {i + 1}: Sun vector in body axes")
    _synthetic_mark(fig, ds)
    return fig


def _sphere(ax, n_u=24, n_v=12):
    u, v = np.mgrid[0 : 2 * np.pi : complex(n_u), 0 : np.pi : complex(n_v)]
    ax.plot_wireframe(
        np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v), color="0.88", lw=0.4
    )
    ticks = (-1, 0, 1)
    lim = (-1.2, 1.2)  # ±1 away from the corners, where two axes' end labels would meet
    ax.set(xlim=lim, ylim=lim, zlim=lim, xticks=ticks, yticks=ticks, zticks=ticks)
    ax.tick_params(labelsize="small", pad=-2)
    ax.set_box_aspect((1, 1, 1))


def momentum_sphere(ds, title="angular momentum K (thin) and Sun (thick), GCRS"):
    """K (thin arrow) and the Sun at t0 (thick arrow) per interval on the unit sphere,
    inertial axes GCRS (P2 fig. 10). Each arrow carries its label (K1, S1, ...) at its tip,
    pushed outward so no arrow hides it; the legend says which is which."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(7.2, 6.6), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    _sphere(ax)
    for i in range(ds.sizes["interval"]):
        c = f"C{i}"
        for vec, name, lw in (
            (ds.K_inertial.values[i], "K", 1.2),
            (ds.sun_inertial_t0.values[i], "S", 3.0),
        ):
            ax.quiver(0, 0, 0, *vec, color=c, lw=lw, arrow_length_ratio=0.08)
            ax.text(
                *(1.18 * np.asarray(vec)),
                f"{name}{i + 1}",
                color=c,
                fontsize="small",
                fontweight="bold" if name == "S" else "normal",
                ha="center",
                va="center",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 0.5},
            )
    ax.set_xlabel("X GCRS [1]", labelpad=-4)
    ax.set_ylabel("Y GCRS [1]", labelpad=-4)
    ax.set_zlabel("Z GCRS [1]", labelpad=-4)
    handles = [Line2D([], [], color=f"C{i}", lw=2) for i in range(ds.sizes["interval"])]
    handles += [Line2D([], [], color="0.3", lw=1.2), Line2D([], [], color="0.3", lw=3.0)]
    names = [f"interval {i + 1}" for i in range(ds.sizes["interval"])]
    names += ["K: angular momentum (thin)", "S: Sun at t₀ (thick)"]
    ax.legend(handles, names, loc="upper left", fontsize="small", framealpha=0.9)
    ax.set_title(title)
    _synthetic_mark(fig, ds)
    return fig


def hodographs(ds, title="body Y axis (blue) and Sun (orange) in O₂ (Xo, Yo, Zo)"):
    """Hodograph of body Y (spiral) and the Sun (smooth) in O₂, one panel per interval
    (P2 fig. 11); panels two rows deep so each is large enough to read."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    n = ds.sizes["interval"]
    ncols = min(3, n)
    nrows = -(-n // ncols)
    fig = Figure(figsize=(3.6 * ncols, 3.6 * nrows + 0.6), layout="constrained")
    for i in range(n):
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="3d")
        _sphere(ax, 18, 9)
        ax.plot(*ds.y_axis_O2.values[i].T, lw=0.7, color="tab:blue")
        ax.plot(*ds.sun_O2.values[i].T, lw=2.2, color="tab:orange")
        ax.set_title(f"interval {i + 1}", fontsize="medium")
        ax.set_xlabel("Xo [1]", labelpad=-6)
        ax.set_ylabel("Yo [1]", labelpad=-6)
        ax.set_zlabel("Zo [1]", labelpad=-6)
    handles = [Line2D([], [], color="tab:blue", lw=1), Line2D([], [], color="tab:orange", lw=2.2)]
    names = ["body Y axis (spiral)", "Sun direction (smooth)"]
    if n < nrows * ncols:  # the free slot of the grid holds the legend
        spare = fig.add_subplot(nrows, ncols, n + 1)
        spare.set_axis_off()
        spare.legend(handles, names, loc="center", fontsize="medium", frameon=False)
    else:
        fig.axes[0].legend(handles, names, loc="upper left", fontsize="small")
    fig.suptitle(title)
    _synthetic_mark(fig, ds)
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
    both["model"].attrs.update(units="1", long_name="rotation model")
    if "parameter_units" in both.coords:  # over the union of both models' parameters
        both = both.assign_coords(
            parameter_units=(
                "parameter",
                [UNITS[str(n)] for n in both["parameter"].values],
                ds_euler["parameter_units"].attrs,
            )
        )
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
