"""Figures of the studies beyond P1's own: corner ψ with factorial effects, PSO convergence.

Built on ``matplotlib.figure.Figure`` (no pyplot state), like :mod:`aocs_lib.plots`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

__all__ = ["corner_effects", "pso_convergence", "spread_strips"]


def corner_effects(ds: xr.Dataset) -> Figure:
    """ψ of every corner (sorted) and the factorial main effects and interactions.

    Parameters
    ----------
    ds : Dataset
        Output of :func:`aocs_lib.studies.corner_sweep` (``psi``, ``status`` over
        ``corner``; ``main_effect``, ``interaction`` if no corner diverged).

    Returns
    -------
    Figure
        Axes ``"corners"`` (ψ sorted, δρ = upper bound in red), ``"main effects"``
        (bar per parameter [deg]) and ``"interactions"`` (heat map [deg]).
    """
    fig = Figure(figsize=(13, 4), layout="constrained")
    ax_c, ax_m, ax_i = fig.subplots(1, 3, width_ratios=(2.2, 1.2, 1.4))
    psi = ds["psi"].values
    order = np.argsort(psi)
    top = ds["drho"].values[order] == ds["drho"].max().item()
    ax_c.bar(np.arange(psi.size), psi[order], color=np.where(top, "tab:red", "tab:blue"))
    ax_c.set(
        xlabel="corner (sorted by ψ)", ylabel="ψ [deg]", title="corners; red: δρ at its upper bound"
    )
    ax_c.set_label("corners")
    if "main_effect" in ds:
        names = [str(x) for x in ds["parameter"].values]
        ax_m.barh(names, ds["main_effect"].values, color="tab:green")
        ax_m.axvline(0, color="k", lw=0.8)
        ax_m.set(xlabel="main effect on ψ [deg]", title="mean(+1) − mean(−1)")
        im = ax_i.imshow(
            ds["interaction"].values,
            cmap="RdBu_r",
            vmin=-np.nanmax(np.abs(ds["interaction"].values)),
            vmax=np.nanmax(np.abs(ds["interaction"].values)),
        )
        ax_i.set_xticks(range(len(names)), names, rotation=60, fontsize="small")
        ax_i.set_yticks(range(len(names)), names, fontsize="small")
        ax_i.set_title("two-factor interactions [deg]")
        fig.colorbar(im, ax=ax_i, shrink=0.8)
    else:
        for ax in (ax_m, ax_i):
            ax.text(0.5, 0.5, "no effects: a corner diverged", ha="center", transform=ax.transAxes)
    ax_m.set_label("main effects")
    ax_i.set_label("interactions")
    return fig


def pso_convergence(results: Mapping[str, xr.Dataset]) -> Figure:
    """Best ψ so far and the spread of the swarm per iteration, one line per case.

    Parameters
    ----------
    results : mapping of label to Dataset
        Outputs of :func:`aocs_lib.studies.pso_worst_case`.
    """
    fig = Figure(figsize=(11, 4), layout="constrained")
    ax_b, ax_s = fig.subplots(1, 2)
    for label, ds in results.items():
        it = ds["iteration"].values
        ax_b.plot(it, ds["best_value"].values, label=label)
        span = (ds["position"] - ds["lower"]) / (ds["upper"] - ds["lower"])
        spread = (span.max("particle") - span.min("particle")).max("parameter")
        ax_s.semilogy(it, np.maximum(spread.values, 1e-6), label=label)
    ax_b.set(xlabel="iteration", ylabel="best ψ so far [deg]", title="swarm best")
    ax_s.set(
        xlabel="iteration",
        ylabel="largest normalised spread",
        title="swarm diameter (1 = whole box)",
    )
    for ax in (ax_b, ax_s):
        ax.legend(fontsize="small")
    ax_b.set_label("best")
    ax_s.set_label("spread")
    return fig


def spread_strips(values, marks=None, x_label="ψ [deg]") -> Figure:
    """One row per quantity: the value of every variant as a dot, coloured by what was
    varied, with reference marks (e.g. a paper's value) on each row.

    Parameters
    ----------
    values : DataFrame
        Tidy: columns ``quantity``, ``value``, ``group`` (what was varied) and ``kept``
        (bool: counted in the range; others are drawn hollow).
    marks : mapping of label to mapping of quantity to value, optional
        Markers per row (``{"P1": {...}, "ours, as loaded": {...}}``).
    """
    import seaborn as sns

    quantities = list(dict.fromkeys(values["quantity"]))
    fig = Figure(figsize=(9, 0.55 * len(quantities) + 1.6), layout="constrained")
    ax = fig.subplots()
    kept = values[values["kept"]]
    sns.stripplot(
        data=kept,
        x="value",
        y="quantity",
        hue="group",
        order=quantities,
        jitter=0.15,
        size=5,
        ax=ax,
        alpha=0.85,
    )
    dropped = values[~values["kept"]]
    if len(dropped):
        rows = [quantities.index(q) for q in dropped["quantity"]]
        ax.scatter(
            dropped["value"],
            rows,
            facecolors="none",
            edgecolors="0.4",
            s=25,
            label="outside P1's criteria (not counted)",
        )
    for (label, by_q), marker in zip((marks or {}).items(), ("*", "D", "s"), strict=False):
        xs = [by_q.get(q, np.nan) for q in quantities]
        ax.scatter(
            xs,
            range(len(quantities)),
            marker=marker,
            s=110 if marker == "*" else 45,
            color="black" if marker == "*" else "tab:red",
            zorder=5,
            label=label,
        )
    ax.set(xlabel=x_label, ylabel="")
    ax.legend(fontsize="small", loc="lower right", ncols=2)
    ax.grid(axis="x", alpha=0.3)
    ax.set_label("spread")
    return fig
