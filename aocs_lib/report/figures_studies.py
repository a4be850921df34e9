"""Figures of the studies beyond P1's own: corner ψ with factorial effects, PSO convergence,
the worst-case search benchmark.

Built on ``matplotlib.figure.Figure`` (no pyplot state), like :mod:`aocs_lib.plots`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

__all__ = ["corner_effects", "pso_convergence", "search_benchmark", "spread_strips"]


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
    """Best ψ so far against the simulations spent, one line per search, and for the
    particle swarms the spread of the swarm per iteration.

    Parameters
    ----------
    results : mapping of label to Dataset
        Outputs of :func:`aocs_lib.studies.worst_case.worst_case`, by any method (a
        swarm's iteration ``i`` has spent ``n_particles * (i + 1)`` simulations).
    """
    fig = Figure(figsize=(11, 4), layout="constrained")
    ax_b, ax_s = fig.subplots(1, 2)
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
    ax_s.set(
        xlabel="swarm iteration",
        ylabel="largest normalised spread",
        title="swarm diameter (1 = whole box)",
    )
    for ax in (ax_b, ax_s):
        if ax.lines:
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


def search_benchmark(ds: xr.Dataset, highlight: str | None = None, budget: int = 300) -> Figure:
    """Best ψ against simulations spent, median and quartiles over seeds per optimiser,
    and the fraction of seeds within ``tol`` of the best-known worst case.

    Parameters
    ----------
    ds : Dataset
        Output of :func:`aocs_lib.methods.search_benchmark.run_benchmark`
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
