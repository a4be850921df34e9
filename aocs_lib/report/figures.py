"""One function per paper figure; each takes Datasets and returns a matplotlib Figure.

Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot state), so they work
under any backend, close themselves when dropped, and display once in JupyterLab.
Members that diverged (``status != 0`` or non-finite ψ) are left out of the plotted
statistics and their number is written on the axes.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
import xarray as xr
from matplotlib import MatplotlibDeprecationWarning
from matplotlib.figure import Figure

from aocs_lib.io import atomic_path
from aocs_lib.methods.statistics import histogram_probabilities
from aocs_lib.parameters import PARAMETERS
from aocs_lib.parameters import label as param_label
from aocs_lib.parameters import symbol as param_symbol
from aocs_lib.sim.simulate import converged

__all__ = ["ensemble_boxplots", "fig7_histograms", "savefig", "tidy_members"]

_FLIERS = {"marker": "+", "markeredgecolor": "tab:red", "markersize": 5}


def _ok_psi(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    return ds["psi"].to_numpy().astype(float), converged(ds)


def tidy_members(members: Mapping[str, xr.Dataset]) -> pd.DataFrame:
    """One row per member of every ensemble: the tidy frame the statistical figures draw.

    Columns: ``ensemble`` (the mapping's key, ordered as given), ``psi`` [deg], ``ok``
    (status 0 and finite ψ), ``weight`` (``1 / n`` of its ensemble, diverged members
    counted in ``n``: the bars of P1 eq. 12 sum to the share that did not diverge) and every
    registered input the Dataset carries, under its name.
    """
    frames = []
    for label, ds in members.items():
        psi, ok = _ok_psi(ds)
        cols = {"ensemble": label, "psi": psi, "ok": ok, "weight": 1.0 / max(psi.size, 1)}
        for name in PARAMETERS:
            if name in ds and ds[name].dims == ds["psi"].dims:
                cols[name] = ds[name].to_numpy().astype(float)
        frames.append(pd.DataFrame(cols))
    out = pd.concat(frames, ignore_index=True)
    out["ensemble"] = pd.Categorical(out["ensemble"], categories=list(members), ordered=True)
    return out


def _diverged_note(ax, n_bad: int, what: str = "not shown") -> None:
    if n_bad:
        ax.text(
            0.99,
            0.01,
            f"{n_bad} diverged, {what}",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize="small",
            color="tab:red",
        )


def _boxes(ax, data, x, order):
    """P1 fig. 6's boxes: quartiles, median (red), whiskers at 1.5 IQR, outliers red ``+``."""
    with warnings.catch_warnings():  # seaborn 0.13.2 passes matplotlib 3.11's deprecated vert=
        warnings.simplefilter("ignore", MatplotlibDeprecationWarning)
        sns.boxplot(
            data=data,
            x=x,
            y="psi",
            order=order,
            whis=1.5,
            color="tab:blue",
            fill=True,
            boxprops={"facecolor": "none", "edgecolor": "tab:blue"},
            whiskerprops={"color": "k"},
            capprops={"color": "k"},
            medianprops={"color": "tab:red"},
            flierprops=_FLIERS,
            ax=ax,
        )


def ensemble_boxplots(
    members: Mapping[str, xr.Dataset],
    group_edges: Sequence[float] | None = None,
    group_by: str = "drho",
) -> Figure:
    """Box plots of the worst relative angle ψ of ensembles (P1 fig. 6), drawn with
    seaborn from :func:`tidy_members`.

    Parameters
    ----------
    members : mapping of label to Dataset
        Ensembles with ``psi`` [deg] (and ``status``); the last also with ``group_by``.
    group_edges : sequence of float, optional
        Bin edges of ``group_by`` for the right panel (default: five equal bins over the
        last ensemble's values).
    group_by : str
        The parameter the last ensemble is grouped by (default the density factor).

    Returns
    -------
    Figure
        Left axes (label ``"by case"``): one box per ensemble. Right axes (label
        ``"by drho"``): the last ensemble grouped by ``group_by`` bin, one box per bin.
        Boxes: quartiles, median, whiskers at 1.5 IQR, outliers as red ``+`` (as P1).

    References
    ----------
    P1 fig. 6 and §8.
    """
    labels = list(members)
    frame = tidy_members(members)
    ok = frame[frame["ok"]]
    last = ok[ok["ensemble"] == labels[-1]]
    drho = frame.loc[frame["ensemble"] == labels[-1], group_by].to_numpy()
    if group_edges is None:
        group_edges = np.linspace(np.nanmin(drho), np.nanmax(drho), 6)
    edges = np.asarray(group_edges, dtype=float)
    names = [f"{a:.2f}–{b:.2f}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    binned = last.assign(
        group=pd.cut(last[group_by], edges, include_lowest=True, labels=names)
    )

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    with sns.axes_style("whitegrid"):
        ax_case, ax_rho = fig.subplots(1, 2, width_ratios=(len(labels), len(names)), sharey=True)
    _boxes(ax_case, ok, "ensemble", labels)
    _boxes(ax_rho, binned, "group", names)
    ax_case.set(xlabel="", ylabel="ψ [deg]", title="by case")
    ax_rho.set(
        xlabel=param_label(group_by),
        ylabel="",
        title=f"{labels[-1]}, grouped by {param_symbol(group_by)}",
    )
    ax_case.set_label("by case")
    ax_rho.set_label("by drho")
    ax_rho.tick_params(axis="x", labelrotation=30)
    _diverged_note(ax_case, int((~frame["ok"]).sum()))
    _diverged_note(ax_rho, int((~frame.loc[frame["ensemble"] == labels[-1], "ok"]).sum()))
    return fig


def fig7_histograms(
    ds_list: Sequence[xr.Dataset],
    labels: Sequence[str],
    bin_deg: float = 0.5,
    p: float = 0.01,
    paper_max_deg: Sequence[float | None] | None = None,
    paper_label: str = "P1",
) -> Figure:
    """Probability of ψ per bin with the DKW band, one panel per ensemble (P1 fig. 7),
    on a common ψ axis; the bars drawn with seaborn from :func:`tidy_members`.

    Parameters
    ----------
    ds_list : sequence of Dataset
        Ensembles with ``psi`` [deg] (and ``status``).
    labels : sequence of str
        One title per ensemble.
    bin_deg : float
        Bin width [deg] (P1: 0.5°).
    p : float
        One minus the confidence of the DKW band (P1: 0.01).
    paper_max_deg : sequence of float or None, optional
        A paper's largest ψ of each ensemble (P1 table 4), drawn as a dashed line.
    paper_label : str
        Whose value that is, for the legend.

    Returns
    -------
    Figure
        Per ensemble an axes labelled ``"histogram"`` with one bar per bin
        (``p = n_Δ / n``), and a twin axes labelled ``"ecdf"`` with the empirical CDF and
        its DKW band (``± eps``, holding for all ψ at once with confidence ``1 - p``:
        what makes P1's histograms "correct with probability 99 %"). The per-bin band
        ``± 2 eps`` is in :func:`aocs_lib.methods.statistics.histogram_probabilities`; drawn as
        error bars it would hide the bars. Every panel shares the ψ axis, and a dotted
        line marks our largest ψ.
        Diverged members count in ``n`` (as ψ = +inf), see
        :func:`aocs_lib.methods.statistics.histogram_probabilities`.

    References
    ----------
    P1 fig. 7, §8 and eq. (12).
    """
    if len(ds_list) != len(labels):
        raise ValueError(f"{len(ds_list)} datasets but {len(labels)} labels")
    if not ds_list:
        raise ValueError("ds_list is empty")
    marks = list(paper_max_deg) if paper_max_deg is not None else [None] * len(ds_list)
    if len(marks) != len(ds_list):
        raise ValueError(f"{len(ds_list)} datasets but {len(marks)} paper_max_deg values")
    frame = tidy_members(dict(zip(labels, ds_list, strict=True)))
    fig = Figure(figsize=(10, 3.2 * len(ds_list)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(ds_list), 1, squeeze=False, sharex=True)[:, 0])
    for ax, ds, label, mark in zip(axes, ds_list, labels, marks, strict=True):
        psi, ok = _ok_psi(ds)
        h = histogram_probabilities(np.where(ok, psi, np.nan), bin_deg=bin_deg, p=p)
        lo, hi = h["bin_lo"].to_numpy(), h["bin_hi"].to_numpy()
        edges = np.concatenate([lo[:1], hi])
        rows = frame[(frame["ensemble"] == label) & frame["ok"]]
        sns.histplot(
            data=rows,
            x="psi",
            weights="weight",
            bins=edges.tolist(),  # a list: seaborn 0.13 compares an array bins with "auto"
            stat="count",
            color="tab:blue",
            alpha=0.7,
            edgecolor="white",
            linewidth=0.5,
            label="p = n_Δ / n per bin",
            ax=ax,
        )
        worst = float(np.nanmax(np.where(ok, psi, np.nan))) if ok.any() else np.nan
        if np.isfinite(worst):
            ax.axvline(worst, color="tab:blue", ls=":", lw=1.2, label=f"ours max {worst:.2f}°")
        if mark is not None and np.isfinite(mark):
            ax.axvline(mark, color="k", ls="--", lw=1.2, label=f"{paper_label} max {mark:.2f}°")
        ax.set(
            xlabel="ψ [deg]",
            ylabel="probability per bin",
            title=f"{label} (n = {h.attrs['n']}, ε = {h.attrs['epsilon']:.4f})",
        )
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_label("histogram")
        twin = ax.twinx()
        ecdf = np.concatenate([[0.0], h["ecdf"].to_numpy()])
        eps = h.attrs["epsilon"]
        twin.step(edges, ecdf, where="post", color="tab:orange", label="empirical CDF")
        twin.fill_between(
            edges,
            np.clip(ecdf - eps, 0, 1),
            np.clip(ecdf + eps, 0, 1),
            step="post",
            color="tab:orange",
            alpha=0.25,
            label=f"DKW band, {1 - p:.0%}",
        )
        twin.set(ylabel="CDF", ylim=(0.0, 1.02))
        twin.set_label("ecdf")
        twin.grid(False)
        _diverged_note(ax, h.attrs["n_nonfinite"], "counted in n, no bar")
        handles = ax.get_legend_handles_labels()
        thandles = twin.get_legend_handles_labels()
        # beside the panel, right of the CDF's axis: inside, it covered the CDF
        ax.legend(
            handles[0] + thandles[0], handles[1] + thandles[1], loc="upper left",
            bbox_to_anchor=(1.1, 1.0), borderaxespad=0.0, fontsize="small",
        )
    return fig


def savefig(fig: Figure, path_stem: str | Path, dpi: int = 150) -> list[Path]:
    """Write ``fig`` as ``<path_stem>.png`` and ``<path_stem>.svg``; return both paths.

    Parent folders are created. A trailing ``.png`` or ``.svg`` in ``path_stem`` is
    dropped; other dots are kept (``fig7_drho1.25`` -> ``fig7_drho1.25.png``). The SVG
    carries no date, so reruns give identical files.
    """
    stem = Path(path_stem)
    if stem.suffix.lower() in (".png", ".svg"):
        stem = stem.with_suffix("")
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        path = stem.parent / f"{stem.name}.{ext}"
        with atomic_path(path) as tmp:  # a reader never sees half a picture
            fig.savefig(tmp, dpi=dpi, format=ext, metadata=None if ext == "png" else {"Date": None})
        paths.append(path)
    return paths
