"""Statistical ensembles sized by Hoeffding/DKW (P1 §7-8, table 4, figs. 6-7)."""

from __future__ import annotations

import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import ensemble
from aocs_lib.methods import statistics as analysis
from aocs_lib.methods.sampling import ParameterSpace, hoeffding_sample_size
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.studies.tables import (
    CASES,
    _ref_attrs,
    _worst_table,
    paper_reference,
    paper_space,
)

_STATS = {
    "mean": "mean",
    "min": "minimum",
    "q1": "first quartile",
    "median": "median",
    "q3": "third quartile",
    "iqr": "interquartile range",
    "whisker_lo": "lower whisker (1.5 IQR)",
    "whisker_hi": "upper whisker (1.5 IQR)",
    "max": "maximum",
}


def ensembles(
    scenario: Scenario,
    *,
    n: int | None = None,
    eps: float = 0.01,
    p: float = 0.01,
    seed: int = 2025,
    drho_fixed: float = 1.25,
    angle_bound_deg: float = 5.0,
    store_dir=None,
    chunk: int = 2048,
    client=None,
    n_timeseries: int = 256,
    timeseries_s: float = 60.0,
    xi_deg: Sequence[float] = (5.0, 10.0, 20.0, 30.0, 40.0),
    sobol_n: int = 256,
    sobol_seed: int = 7,
    bin_deg: float = 0.5,
    wilks_confidence: float = 0.99,
    replace_foreign_stores: bool = False,
    progress: bool = True,
) -> tuple[xr.Dataset, dict[str, xr.Dataset]]:
    """P1's two statistical ensembles and what is read from them (P1 §7-8, table 4, figs 6-7).

    Parameters
    ----------
    scenario : Scenario
    n : int, optional
        Members per ensemble; default ``hoeffding_sample_size(eps, p)`` (26 492 for
        ``eps = p = 0.01``). ``eps`` and ``p`` are validated even when ``n`` is given.
    eps, p : float
        DKW accuracy of the empirical CDF and one minus its confidence, both in (0, 1).
    seed : int
        Sample seed of both ensembles (the same uniform numbers, so the two cases differ
        only in δρ and its column). The time-series ensemble draws ``n_timeseries``
        members with the same seed over the 7-parameter space, i.e. the first members of
        the 7-parameter ensemble: its ψ must equal theirs (a built-in check).
    drho_fixed : float
        δρ of the six-parameter case (P1: 1.25, the upper bound).
    angle_bound_deg : float
        Half-range of the misalignment angles [deg].
    store_dir : path, optional
        Directory of the zarr stores ``ensembles_6.zarr`` and ``ensembles_7.zarr``
        (resumed if present, see :func:`aocs_lib.ensemble.run`); ``None``: in memory.
    chunk, client, progress
        Passed to :func:`aocs_lib.ensemble.run`.
    n_timeseries, timeseries_s
        Size of the time-series ensemble (7 parameters) and its decimation [s], for the
        ECSS interpretations; ``n_timeseries = 0`` skips it.
    xi_deg : sequence of float
        Requirements ξ [deg] for the ECSS interpretations.
    sobol_n : int
        Base size of the Sobol' design (power of two; ``sobol_n * (7 + 2)`` runs);
        ``0`` skips the indices.
    sobol_seed : int
        Seed of the scrambled Sobol' sequence.
    bin_deg : float
        Histogram bin width [deg] (P1: 0.5).
    wilks_confidence : float
        Confidence of the Wilks statement.
    replace_foreign_stores : bool
        If a store in ``store_dir`` belongs to another run (e.g. the scenario changed
        since), delete it with a warning and start afresh; default: refuse
        (``ValueError``).

    Returns
    -------
    summary : Dataset
        Dimension ``case`` (``six_params``, ``seven_params``): ``n_members``,
        ``n_diverged``, ``psi_<stat>`` box statistics [deg], ``n_outliers``; table 4
        (``table4_*`` over ``case, table4_row``); histogram ``count``, ``probability``
        (``_lo``/``_hi``: per-bin DKW band) and ``ecdf`` (``_lo``/``_hi``) over
        ``case, bin`` with ``bin_lo``/``bin_hi`` [deg]; ``dkw_epsilon``;
        ``wilks_quantile``. Over ``xi``: ``ecss_ensemble``, ``ecss_temporal_min``,
        ``ecss_temporal_mean``, ``ecss_mixed``. Over ``parameter``:
        ``sobol_first_order``, ``sobol_total_order`` (+ 95 % bootstrap bounds).
    members : dict of Dataset
        ``"six_params"``, ``"seven_params"`` (the member ensembles) and, unless skipped,
        ``"timeseries"``.

    Raises
    ------
    ValueError
        ``eps`` or ``p`` outside (0, 1), ``n < 1``, a store of another run, a
        ``sobol_n`` that is not a power of two.
    """
    n_hoeffding = hoeffding_sample_size(eps, p)
    n = n_hoeffding if n is None else n
    spaces = {
        "six_params": paper_space(angle_bound_deg, drho=drho_fixed),
        "seven_params": paper_space(angle_bound_deg),
    }
    stores = {"six_params": "ensembles_6.zarr", "seven_params": "ensembles_7.zarr"}
    members = {}
    for case, space in spaces.items():
        store = None if store_dir is None else Path(store_dir) / stores[case]
        kw = dict(store=store, chunk=chunk, client=client, progress=progress)
        try:
            members[case] = ensemble.run(scenario, space, n, seed, **kw)
        except ValueError as exc:
            if not (replace_foreign_stores and "belongs to another ensemble" in str(exc)):
                raise
            warnings.warn(f"replacing {store}: {exc}", stacklevel=2)
            shutil.rmtree(store)
            members[case] = ensemble.run(scenario, space, n, seed, **kw)
    ref = paper_reference()
    per_case = [_case_summary(members[c], scenario, c, ref, bin_deg, p) for c in CASES]
    summary = xr.concat(per_case, dim="case", join="outer", combine_attrs="override")
    summary["case"] = np.array(CASES, dtype=object)
    summary["case"].attrs.update(units="1", long_name="P1 case (delta rho fixed / random)")
    _fill_empty_bins(summary, bin_deg)
    wilks = {c: analysis.wilks_statement(n, wilks_confidence, _psi_max(members[c])) for c in CASES}
    summary["wilks_quantile"] = (
        "case",
        [wilks[c]["quantile"] for c in CASES],
        {
            "units": "1",
            "long_name": f"quantile of psi bounded by the ensemble maximum with "
            f"{wilks_confidence:.0%} confidence (first-order Wilks)",
        },
    )

    attrs = provenance(
        scenario,
        study="statistical ensembles (P1 §7-8, table 4, figs 6-7)",
        seed=int(seed),
        noise=scenario.noise,
        sampler="uniform",
        n=int(n),
        n_hoeffding=int(n_hoeffding),
        eps=float(eps),
        p=float(p),
        drho_fixed=float(drho_fixed),
        angle_bound_deg=float(angle_bound_deg),
        bin_deg=float(bin_deg),
        **{f"wilks_text_{c}": wilks[c]["text"] for c in CASES},
        **_ref_attrs("P1_table4_six_params", ref["table4"]["six_params"]),
        **_ref_attrs("P1_table4_seven_params", ref["table4"]["seven_params"]),
        P1_hoeffding_n=int(ref["hoeffding"]["n"]),
    )
    med = {c: float(summary["psi_median"].sel(case=c)) for c in CASES}
    attrs["median_six_minus_seven_deg"] = med["six_params"] - med["seven_params"]

    if n_timeseries:
        ts = ensemble.run(
            scenario,
            spaces["seven_params"],
            n_timeseries,
            seed,
            timeseries=timeseries_s,
            chunk=chunk,
            client=client,
            progress=progress,
        ).load()
        members["timeseries"] = ts
        # simulate names the angle dimension "angle"; ecss_interpretations expects "axis"
        angles = ts["angles"]
        ecss = analysis.ecss_interpretations(angles, np.asarray(xi_deg, dtype=float))
        for k in ("ensemble", "temporal_min", "temporal_mean", "mixed"):
            summary[f"ecss_{k}"] = ecss[k]
        summary["xi"].attrs.update(units="deg", long_name="attitude requirement xi")
        check = np.array_equal(
            ts["psi"].values, members["seven_params"]["psi"].values[: min(n_timeseries, n)]
        )
        attrs.update(
            n_timeseries=int(n_timeseries),
            timeseries_s=float(timeseries_s),
            timeseries_psi_matches_ensemble=int(check),
        )
    if sobol_n:
        sob = analysis.sobol_indices(
            lambda df: _psi_or_nan(simulate(scenario, df)),
            spaces["seven_params"],
            sobol_n,
            sobol_seed,
            confidence_level=0.95,
        )
        for k in sob.data_vars:
            summary[f"sobol_{k}"] = sob[k]
        summary["parameter"] = summary["parameter"].astype(object)
        summary["parameter"].attrs.update(units="1", long_name="parameter name")
        attrs.update(sobol_n=int(sobol_n), sobol_seed=int(sobol_seed))
        attrs["sobol_n_evaluations"] = int(sob.attrs["n_evaluations"])
    summary.attrs = attrs
    return summary, members


def _fill_empty_bins(summary: xr.Dataset, bin_deg: float) -> None:
    """Bins outside one case's range (after the outer join): empty, CDF 0 below, 1 above."""
    for k in ("count", "probability", "probability_lo"):
        attrs = summary[k].attrs
        summary[k] = summary[k].fillna(0)
        summary[k].attrs = attrs
    summary["count"] = summary["count"].astype(np.int64)
    eps = summary["dkw_epsilon"]
    attrs = summary["probability_hi"].attrs
    summary["probability_hi"] = summary["probability_hi"].fillna(np.minimum(2 * eps, 1.0))
    summary["probability_hi"].attrs = attrs
    for k in ("ecdf", "ecdf_lo", "ecdf_hi"):
        attrs = summary[k].attrs
        a = summary[k].transpose("case", "bin").values.copy()
        for row in a:
            seen = np.flatnonzero(np.isfinite(row))
            row[: seen[0]] = 0.0 if k != "ecdf_hi" else row[seen[0]]
            row[seen[-1] + 1 :] = row[seen[-1]]
        summary[k] = (("case", "bin"), a, attrs)
    summary.coords["bin_hi"] = ("bin", summary["bin"].values + bin_deg)
    summary["bin_hi"].attrs.update(units="deg", long_name="upper bin edge of psi")


def _psi_max(ds) -> float:
    psi = ds["psi"].values
    ok = ds["status"].values == 0
    return float(psi[ok].max()) if ok.any() else float("nan")


def _psi_or_nan(ds) -> np.ndarray:
    return np.where(ds["status"].values == 0, ds["psi"].values, np.nan)


def _case_summary(ds, scenario, case, ref, bin_deg, p) -> xr.Dataset:
    """One case's table 4 row, box statistics and histogram (dims table4_row, bin)."""
    ds = ds[["psi", "status", *ParameterSpace.default().names]].load()
    tab, _ = _worst_table(ds, scenario, "table4", ref["table4"][case], "P1 table 4 (worst member)")
    psi = _psi_or_nan(ds)
    try:
        box = analysis.box_stats(psi)
    except ValueError:  # every member diverged: no statistics, the counts say why
        box = pd.Series({k: np.nan for k in _STATS} | {"n_outliers": 0})
    out = tab
    for k, what in _STATS.items():
        out[f"psi_{k}"] = ((), float(box[k]), {"units": "deg", "long_name": f"{what} of psi"})
    out["n_outliers"] = ((), int(box["n_outliers"]), {"units": "1", "long_name": "box outliers"})
    out["n_members"] = ((), int(psi.size), {"units": "1", "long_name": "members"})
    out["n_diverged"] = (
        (),
        int((~np.isfinite(psi)).sum()),
        {"units": "1", "long_name": "members that diverged (kept, status = 1)"},
    )
    hist = analysis.histogram_probabilities(psi, bin_deg=bin_deg, p=p)
    hist = hist.swap_dims(bin="bin_lo").drop_vars("bin").rename(bin_lo="bin")
    hist = hist.reset_coords("bin_hi", drop=True)
    out["dkw_epsilon"] = (
        (),
        float(hist.attrs["epsilon"]),
        {"units": "1", "long_name": f"DKW half-width of the CDF band ({1 - p:.0%} confidence)"},
    )
    hist.attrs = {}
    out = xr.merge([out, hist], combine_attrs="override")
    out["bin"].attrs.update(units="deg", long_name="lower bin edge of psi")
    return out


def histogram_of(summary: xr.Dataset, case: str) -> xr.Dataset:
    """One case's histogram from a summary, in the layout of ``histogram_probabilities``."""
    h = summary.sel(case=case)[
        ["count", "probability", "probability_lo", "probability_hi", "ecdf", "ecdf_lo", "ecdf_hi"]
    ]
    return h.dropna("bin", subset=["ecdf"])


