"""Figures of the studies beyond P1's own: corner ψ with factorial effects, PSO convergence,
the worst-case search benchmark.

Built on ``matplotlib.figure.Figure`` (no pyplot state), like :mod:`aocs_lib.report.figures`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np
import pandas as pd
import seaborn as sns
import xarray as xr
from matplotlib.figure import Figure

from aocs_lib.parameters import symbol

__all__ = ["corner_effects", "pso_convergence", "search_benchmark", "spread_strips"]


def _heatmap(inter: pd.DataFrame, lim: float, ax) -> None:
    """The interaction matrix [deg], annotated, on a colour scale symmetric about 0."""
    sns.heatmap(
        inter,
        cmap="RdBu_r",
        vmin=-lim,
        vmax=lim,
        center=0.0,
        annot=True,
        fmt=".1f",
        annot_kws={"fontsize": "x-small"},
        square=True,
        cbar_kws={"label": "ψ [deg]", "shrink": 0.8},
        ax=ax,
    )


def corner_effects(ds: xr.Dataset, upper_of: str = "drho") -> Figure:
    """ψ of every corner (sorted) and the factorial main effects and interactions, drawn
    with seaborn from tidy frames of the corner Dataset, parameters by registry symbol.

    Parameters
    ----------
    ds : Dataset
        Output of :func:`aocs_lib.studies.corners.corner_sweep` (``psi``, ``status`` over
        ``corner``; ``main_effect``, ``interaction`` if no corner diverged).
    upper_of : str
        The parameter whose upper bound colours the corners (P1: the density factor).

    Returns
    -------
    Figure
        Axes ``"corners"`` (ψ sorted, ``upper_of`` at its upper bound in red), ``"main
        effects"`` (bar per parameter [deg]: mean ψ at +1 minus mean at −1) and
        ``"interactions"`` (heat map [deg]).
    """
    fig = Figure(figsize=(13, 4.2), layout="constrained")
    ax_c, ax_m, ax_i = fig.subplots(1, 3, width_ratios=(2.2, 1.2, 1.5))
    sym = symbol(upper_of)
    lower, upper = f"{sym} at its lower bound", f"{sym} at its upper bound"
    top = ds[upper_of].values == ds[upper_of].max().item()
    corners = pd.DataFrame(
        {"psi": ds["psi"].values, "where": np.where(top, upper, lower)}
    ).sort_values("psi", ignore_index=True)
    corners["rank"] = np.arange(len(corners))
    sns.barplot(
        data=corners,
        x="rank",
        y="psi",
        hue="where",
        hue_order=[lower, upper],
        palette={lower: "tab:blue", upper: "tab:red"},
        dodge=False,
        width=0.9,
        native_scale=True,
        ax=ax_c,
    )
    ax_c.set(xlabel="corner (sorted by ψ)", ylabel="ψ [deg]", title=f"{len(corners)} corners")
    ax_c.legend(title=None, fontsize="small", loc="upper left")
    ax_c.set_label("corners")
    if "main_effect" in ds:
        names = [str(x) for x in ds["parameter"].values]
        symbols = [symbol(n) for n in names]
        effects = pd.DataFrame({"parameter": symbols, "effect": ds["main_effect"].values})
        sns.barplot(data=effects, x="effect", y="parameter", color="tab:green", ax=ax_m)
        ax_m.axvline(0, color="k", lw=0.8)
        ax_m.set(xlabel="main effect on ψ [deg]", ylabel="", title="mean(+1) − mean(−1)")
        inter = pd.DataFrame(ds["interaction"].values, index=symbols, columns=symbols)
        lim = float(np.nanmax(np.abs(inter.values)))
        with warnings.catch_warnings():  # seaborn 0.13.2 calls matplotlib 3.11's set_bad
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            _heatmap(inter, lim, ax_i)
        ax_i.set_title("two-factor interactions [deg]")
        ax_i.tick_params(axis="x", labelrotation=0)
        ax_i.tick_params(axis="y", labelrotation=0)
    else:
        for ax in (ax_m, ax_i):
            ax.text(0.5, 0.5, "no effects: a corner diverged", ha="center", transform=ax.transAxes)
    ax_m.set_label("main effects")
    ax_i.set_label("interactions")
    return fig


def pso_convergence(
    results: Mapping[str, xr.Dataset], marks: Mapping[str, tuple[float, float]] | None = None
) -> Figure:
    """Best ψ so far against the simulations spent, one line per search, and for the
    particle swarms the spread of the swarm per iteration (that panel only where a
    search is a swarm).

    Parameters
    ----------
    results : mapping of label to Dataset
        Outputs of :func:`aocs_lib.studies.worst_case.worst_case`, by any method (a
        swarm's iteration ``i`` has spent ``n_particles * (i + 1)`` simulations).
    marks : mapping of label to (simulations, ψ [deg]), optional
        Reference results drawn as stars, e.g. a paper's swarm (P1 tables 5–6).
    """
    swarms = [ds for ds in results.values() if "simulation" not in ds.dims]
    fig = Figure(figsize=(11 if swarms else 6.5, 5.2), layout="constrained")
    # the swarm diameter only where a search is a swarm: no empty panel
    ax_b, ax_s = fig.subplots(1, 2) if swarms else (fig.subplots(), None)
    for (label, (n_sim, psi)), marker in zip((marks or {}).items(), ("*", "P", "X"),
                                             strict=False):
        ax_b.scatter([n_sim], [psi], marker=marker, s=140, color="k", zorder=5,
                     label=f"{label}: {psi:.2f}° in {n_sim:.0f}")
    for label, ds in results.items():
        if "simulation" in ds.dims:  # a search method: every simulation in order
            n = np.arange(1, ds.sizes["simulation"] + 1)
            ax_b.plot(n, ds["best_so_far"].values, label=f"{label} ({ds['method'].item()})")
            continue
        it = ds["iteration"].values
        ax_b.plot(
            int(ds["n_particles"]) * (it + 1), ds["best_value"].values, label=f"{label} (pso)"
        )
        span = (ds["position"] - ds["lower"]) / (ds["upper"] - ds["lower"])
        spread = (span.max("particle") - span.min("particle")).max("parameter")
        ax_s.semilogy(it, np.maximum(spread.values, 1e-6), label=label)
    ax_b.set(xlabel="simulations", ylabel="best ψ so far [deg]", title="best found", xscale="log")
    if ax_b.lines or ax_b.collections:  # below both axes: the curves fill the box
        fig.legend(*ax_b.get_legend_handles_labels(), loc="outside lower center", ncols=2,
                   fontsize="small", markerscale=0.6)
    ax_b.set_label("best")
    if ax_s is not None:
        ax_s.set(
            xlabel="swarm iteration",
            ylabel="largest normalised spread",
            title="swarm diameter (1 = whole box)",
        )
        ax_s.legend(fontsize="small")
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
    # below the axes: inside, any corner of the box covers some row's dots
    handles, labels = ax.get_legend_handles_labels()
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize="small")
    ax.grid(axis="x", alpha=0.3)
    ax.set_label("spread")
    return fig


def search_benchmark(ds: xr.Dataset, highlight: str | None = None, budget: int = 300) -> Figure:
    """Best ψ against simulations spent, median and quartiles over seeds per optimiser,
    and the fraction of seeds within ``tol`` of the best-known worst case.

    Parameters
    ----------
    ds : Dataset
        Output of :func:`aocs_lib.studies.search_benchmark.run_benchmark`
        (``best_so_far`` over case, optimizer, seed, simulation; ``psi_star``, ``tol``).
    highlight : str, optional
        An optimiser drawn thicker (the default method).
    budget : int
        A budget marked by a vertical line [simulations].

    Returns
    -------
    Figure
        One column per case: axes ``"best psi <case>"`` (log simulations; dashed:
        ψ*, dotted: (1 - tol) ψ*) and ``"within tol <case>"``.
    """
    cases = [str(c) for c in ds["case"].values]
    fig = Figure(figsize=(6.5 * len(cases), 8), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, len(cases), squeeze=False))
    tol = float(ds["tol"]) if "tol" in ds else 0.01
    sims = ds["simulation"].values
    colours = {str(o): f"C{k % 10}" for k, o in enumerate(ds["optimizer"].values)}
    for col, case in enumerate(cases):
        sub = ds.sel(case=case)
        star = float(sub["psi_star"])
        name = f"{int(sub['n_free'])} free parameters" if "n_free" in sub else case
        ax_b, ax_f = axes[0, col], axes[1, col]
        for opt in sub["optimizer"].values:
            curve = sub["best_so_far"].sel(optimizer=opt)
            q = np.nanquantile(curve.values, [0.25, 0.5, 0.75], axis=0)
            lw = 2.8 if str(opt) == highlight else 1.3
            c = colours[str(opt)]
            ax_b.plot(sims, q[1], color=c, lw=lw, label=str(opt))
            ax_b.fill_between(sims, q[0], q[2], color=c, alpha=0.12, lw=0)
            frac = (curve >= (1 - tol) * star).mean("seed")
            ax_f.plot(sims, frac.values, color=c, lw=lw, label=str(opt))
        ax_b.axhline(star, color="k", ls="--", lw=1)
        ax_b.axhline((1 - tol) * star, color="k", ls=":", lw=1)
        lo = np.nanquantile(sub["best_so_far"].isel(simulation=min(49, sims.size - 1)), 0.25)
        ax_b.set_ylim(max(0.0, lo - 2.0), star * 1.03)
        ax_b.set(
            xscale="log",
            xlabel="simulations",
            ylabel="best ψ so far [deg]",
            title=f"{name}: median and quartiles over {sub.sizes['seed']} seeds; ψ* = {star:.2f}°",
        )
        ax_f.axhline(0.95, color="0.5", lw=0.8)
        ax_f.set(
            xscale="log",
            xlabel="simulations",
            ylim=(-0.02, 1.02),
            ylabel=f"fraction of seeds within {100 * tol:g} % of ψ*",
            title=f"{name}: found the worst case",
        )
        for ax in (ax_b, ax_f):
            if sims[0] <= budget <= sims[-1]:
                ax.axvline(budget, color="0.6", lw=0.8, ls="-.")
        ax_b.set_label(f"best psi {case}")
        ax_f.set_label(f"within tol {case}")
    axes[1, 0].legend(fontsize="small", ncols=2, loc="upper left")
    return fig
