"""P1 figures 3-5 of the nominal study, from :func:`aocs_lib.studies.nominal.nominal_dataset`.

Each function takes the nominal Dataset and returns a ``matplotlib.figure.Figure``
built without pyplot state (as in :mod:`aocs_lib.report.figures`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from aocs_lib.studies.nominal import NOMINAL_TITLES

__all__ = ["fig3_reference_motion", "fig4_relative_motion", "fig5_torques", "relative_angles"]

_ANGLE_LABEL = {"alpha": "α", "beta": "β", "gamma": "γ"}


def fig3_reference_motion(ds: xr.Dataset) -> Figure:
    """Reference angles α, β, γ of R relative to O1 over one orbit (P1 fig. 3)."""
    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.add_subplot()
    t_min = ds["u_time"].values / 60.0
    for a in ds["angle"].values:
        ax.plot(t_min, ds["reference_angles"].sel(angle=a), label=_ANGLE_LABEL[str(a)])
    ax.set(
        xlabel="time [min] (one orbit)", ylabel="angle [deg]", title="Reference motion (R rel. O₁)"
    )
    ax.axhline(0, color="0.7", lw=0.8)
    ax.legend(ncols=3)
    return fig


def fig4_relative_motion(ds: xr.Dataset, cases=None, paper_psi_deg: float | None = None) -> Figure:
    """2-3-1 angles of B relative to R over the run, one panel per case (P1 fig. 4)."""
    cases = list(ds["case"].values) if cases is None else list(cases)
    fig = Figure(figsize=(8, 2.6 * len(cases)), layout="constrained")
    axes = fig.subplots(len(cases), 1, sharex=True, squeeze=False)[:, 0]
    t_h = ds["time"].values / 3600.0
    for ax, c in zip(axes, cases, strict=True):
        sub = ds.sel(case=c)
        for a in ds["angle"].values:
            ax.plot(t_h, sub["angles"].sel(angle=a), lw=0.8, label=_ANGLE_LABEL[str(a)])
        title = f"{NOMINAL_TITLES.get(str(c), c)}: ψ = {float(sub['psi']):.2f}°"
        if paper_psi_deg is not None:
            title += f" (paper ≈ {paper_psi_deg:g}°)"
            for s in (-1, 1):
                ax.axhline(s * paper_psi_deg, color="0.5", ls=":", lw=0.8)
        ax.set(ylabel="angle [deg]", title=title)
    handles, names = axes[0].get_legend_handles_labels()
    if paper_psi_deg is not None:
        handles.append(axes[0].lines[-1])
        names.append(f"± paper's ψ ({paper_psi_deg:g}°)")
    fig.legend(handles, names, loc="outside lower center", ncols=4, fontsize="small")
    axes[-1].set_xlabel("time [h]")
    return fig


def fig5_torques(ds: xr.Dataset, case: str = "unperturbed") -> Figure:
    """Ideal (wanted) torque, magnetic (produced) torque and their difference (P1 fig. 5)."""
    sub = ds.sel(case=case)
    fig = Figure(figsize=(8, 7), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    t_h = ds["time"].values / 3600.0
    panels = (
        ("torque_ideal", "ideal torque"),
        ("torque_magnetic", "magnetic torque"),
        ("torque_difference", "ideal − magnetic"),
    )
    for ax, (v, title) in zip(axes, panels, strict=True):
        for i, a in enumerate(ds["axis"].values):
            ax.plot(t_h, 1e9 * sub[v].isel(axis=i), lw=0.7, label=str(a))
        peak = 1e9 * np.nanmax(np.abs(sub[v].values))
        ax.set(
            ylabel="torque [nN m]",
            title=f"{title} ({NOMINAL_TITLES.get(case, case)}); max |component| = {peak:.3g} nN m",
        )
    # one legend below the panels: inside, it covered the peaks of axis 3
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=3,
               fontsize="small", title="body axis")
    axes[-1].set_xlabel("time [h]")
    return fig


def relative_angles(runs, orbital_period_s: float) -> Figure:
    """2-3-1 angles of B relative to R of several runs, one panel each, shared axes.

    Parameters
    ----------
    runs : mapping of label to Dataset
        One member each (``angles`` over ``time`` and ``angle``, ``psi``), e.g. from
        :func:`aocs_lib.explorer.run_member`.
    orbital_period_s : float
        For the time axis in orbits [s].

    Returns
    -------
    Figure
        One axes per run, titled with its label and ψ [deg]; the largest ``|angle|`` of each
        run marked by a dotted line at ±ψ.
    """
    labels = list(runs)
    fig = Figure(figsize=(8, 1.2 + 2.1 * len(labels)), layout="constrained")
    axes = fig.subplots(len(labels), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for ax, label in zip(axes, labels, strict=True):
        ds = runs[label]
        t = ds["time"].values / orbital_period_s
        for a in ds["angle"].values:
            ax.plot(t, ds["angles"].sel(angle=a), lw=1.0, label=_ANGLE_LABEL[str(a)])
        psi = float(ds["psi"])
        for s in (-1, 1):
            ax.axhline(s * psi, color="0.5", ls=":", lw=0.8)
        ax.set(ylabel="angle [deg]", title=f"{label}: ψ = {psi:.2f}°")
        ax.grid(alpha=0.3)
    axes[0].legend(ncols=3, fontsize="small", loc="upper left", title="B relative to R")
    axes[-1].set_xlabel("time [orbits]")
    return fig
