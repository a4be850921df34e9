"""One function per paper figure; each takes Datasets and returns a matplotlib Figure.

Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot state), so they work
under any backend, close themselves when dropped, and display once in JupyterLab.
Members that diverged (``status != 0`` or non-finite ψ) are left out of the plotted
statistics and their number is written on the axes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
import xarray as xr
from matplotlib.figure import Figure

from aocs_lib.methods.statistics import histogram_probabilities
from aocs_lib.parameters import label as param_label

__all__ = ["ensemble_boxplots", "fig7_histograms", "savefig"]

_FLIERS = {"marker": "+", "markeredgecolor": "tab:red", "markersize": 5}


def _ok_psi(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    psi = ds["psi"].to_numpy().astype(float)
    ok = np.isfinite(psi)
    if "status" in ds:
        ok &= ds["status"].to_numpy() == 0
    return psi, ok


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


def ensemble_boxplots(
    members: Mapping[str, xr.Dataset],
    group_edges: Sequence[float] | None = None,
    group_by: str = "drho",
) -> Figure:
    """Box plots of the worst relative angle ψ of ensembles (P1 fig. 6).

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
    groups_case, n_bad = [], 0
    for ds in members.values():
        psi, ok = _ok_psi(ds)
        groups_case.append(psi[ok])
        n_bad += int((~ok).sum())

    last = members[labels[-1]]
    psi7, ok7 = _ok_psi(last)
    drho = last[group_by].to_numpy().astype(float)
    if group_edges is None:
        group_edges = np.linspace(np.nanmin(drho), np.nanmax(drho), 6)
    edges = np.asarray(group_edges, dtype=float)
    codes = pd.cut(drho[ok7], edges, include_lowest=True).codes
    names = [f"{a:.2f}–{b:.2f}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    groups_rho = [psi7[ok7][codes == k] for k in range(len(names))]

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    with sns.axes_style("whitegrid"):
        ax_case, ax_rho = fig.subplots(1, 2, width_ratios=(len(labels), len(names)), sharey=True)
    for ax, groups, ticks in ((ax_case, groups_case, labels), (ax_rho, groups_rho, names)):
        ax.boxplot(
            groups,
            tick_labels=ticks,
            whis=1.5,
            patch_artist=True,
            flierprops=_FLIERS,
            boxprops={"facecolor": "none", "edgecolor": "tab:blue"},
            medianprops={"color": "tab:red"},
        )
    symbol = param_label(group_by).split(" [")[0]
    ax_case.set(xlabel="", ylabel="ψ [deg]", title="by case")
    ax_rho.set(xlabel=param_label(group_by), ylabel="", title=f"{labels[-1]}, grouped by {symbol}")
    ax_case.set_label("by case")
    ax_rho.set_label("by drho")
    ax_rho.tick_params(axis="x", labelrotation=30)
    _diverged_note(ax_case, n_bad)
    _diverged_note(ax_rho, int((~ok7).sum()))
    return fig


def fig7_histograms(
    ds_list: Sequence[xr.Dataset],
    labels: Sequence[str],
    bin_deg: float = 0.5,
    p: float = 0.01,
) -> Figure:
    """Probability of ψ per bin with the DKW band, one panel per ensemble (P1 fig. 7).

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

    Returns
    -------
    Figure
        Per ensemble an axes labelled ``"histogram"`` with one bar per bin
        (``p = n_Δ / n``), and a twin axes labelled ``"ecdf"`` with the empirical CDF and
        its DKW band (``± eps``, holding for all ψ at once with confidence ``1 - p``:
        what makes P1's histograms "correct with probability 99 %"). The per-bin band
        ``± 2 eps`` is in :func:`aocs_lib.analysis.histogram_probabilities`; drawn as
        error bars it would hide the bars.
        Diverged members count in ``n`` (as ψ = +inf), see
        :func:`aocs_lib.analysis.histogram_probabilities`.

    References
    ----------
    P1 fig. 7, §8 and eq. (12).
    """
    if len(ds_list) != len(labels):
        raise ValueError(f"{len(ds_list)} datasets but {len(labels)} labels")
    if not ds_list:
        raise ValueError("ds_list is empty")
    fig = Figure(figsize=(8, 3.2 * len(ds_list)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(ds_list), 1, squeeze=False)[:, 0])
    for ax, ds, label in zip(axes, ds_list, labels, strict=True):
        psi, ok = _ok_psi(ds)
        h = histogram_probabilities(np.where(ok, psi, np.nan), bin_deg=bin_deg, p=p)
        lo, hi = h["bin_lo"].to_numpy(), h["bin_hi"].to_numpy()
        prob = h["probability"].to_numpy()
        ax.bar(
            lo,
            prob,
            width=hi - lo,
            align="edge",
            color="tab:blue",
            alpha=0.7,
            edgecolor="white",
            linewidth=0.5,
            label="p = n_Δ / n per bin",
        )
        ax.set(
            xlabel="ψ [deg]",
            ylabel="probability per bin",
            title=f"{label} (n = {h.attrs['n']}, ε = {h.attrs['epsilon']:.4f})",
        )
        ax.set_label("histogram")
        twin = ax.twinx()
        edges = np.concatenate([lo[:1], hi])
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
        ax.legend(
            handles[0] + thandles[0], handles[1] + thandles[1], loc="center right", fontsize="small"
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
        fig.savefig(path, dpi=dpi, metadata=None if ext == "png" else {"Date": None})
        paths.append(path)
    return paths
