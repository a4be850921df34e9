"""Statistical ensembles sized by Hoeffding/DKW, and what is read from them.

A short sequence of calls, each usable alone:

1. :func:`run_cases` — one seeded ensemble per case (a case is a
   :class:`~aocs_lib.space.ParameterSpace`), streamed to zarr when a store
   folder is given (:func:`aocs_lib.methods.ensemble.run`);
2. :func:`summarize` — per case: box statistics, the histogram of ψ with its DKW
   band, the worst member, the Wilks statement (a pure function of the members);
3. :func:`time_statistics` — the ECSS ensemble / temporal / mixed interpretations of
   the whole ensemble from its per-member error histograms, checked against members
   with stored time series;
4. :func:`sensitivity` — Sobol' indices of ψ (runs its own design through the
   simulator).

:func:`ensembles` runs them in that order with the sizes of a profile.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.checks import agree
from aocs_lib.methods import ensemble, requirements, statistics
from aocs_lib.methods.sampling import hoeffding_sample_size
from aocs_lib.parameters import PARAMETERS
from aocs_lib.profiles import ENSEMBLE_CHUNK, EnsembleSizes
from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.kernel import STATUS_COARSE
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import STEP_ATTRS, psi_or_nan, step_check, study_provenance

__all__ = [
    "CHECKED_MEMBERS",
    "ensembles",
    "requirement_histograms",
    "run_cases",
    "sensitivity",
    "store_path",
    "summarize",
    "time_statistics",
]

#: members of each case whose ψ is rerun at finer steps (the step error of the ensemble's
#: headline): the worst few, then the one at the median
CHECKED_MEMBERS = 3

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


def store_path(store_dir, case: str, scenario: Scenario, space, n, seed, timeseries=None) -> Path:
    """Zarr store of one ensemble: ``<store_dir>/ensemble_<case>-<run>.zarr``.

    ``<run>`` is a digest of the run's identity (scenario, space, size, seed, time
    series), so a changed scenario gets a new store instead of meeting (or deleting)
    the old one, and an interrupted run finds its own store to resume.
    """
    ident = ensemble.store_identity(scenario, space, n, seed, "uniform", timeseries)
    run = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:10]
    return Path(store_dir) / f"ensemble_{case}-{run}.zarr"


def run_cases(
    scenario: Scenario,
    cases: Mapping[str, ParameterSpace],
    n: int,
    seed: int,
    *,
    store_dir=None,
    chunk: int = ENSEMBLE_CHUNK,
    client=None,
    timeseries: float | None = None,
    progress: bool = True,
    angle_histogram_deg: float | None = ensemble.HISTOGRAM_DEG,
) -> dict[str, xr.Dataset]:
    """One ensemble of ``n`` members per case, all drawn with the same ``seed``.

    With the same seed the cases use the same uniform numbers, so cases that differ
    only in a fixed parameter differ only in that column. ``store_dir``: stream each
    ensemble to :func:`store_path` (resumed when it exists; never deleted).
    ``angle_histogram_deg``: each member's error histogram (:func:`ensemble.run`;
    ``None``: none, ~5 % less kernel time).
    """
    out = {}
    for case, space in cases.items():
        store = None
        if store_dir is not None:
            store = store_path(store_dir, case, scenario, space, n, seed, timeseries)
        out[case] = ensemble.run(
            scenario,
            space,
            n,
            seed,
            store=store,
            chunk=chunk,
            client=client,
            timeseries=timeseries,
            progress=progress,
            angle_histogram_deg=angle_histogram_deg,
        )
    return out


def _case_summary(ds: xr.Dataset, J_nominal, bin_deg: float, p: float) -> xr.Dataset:
    """One case's box statistics, histogram (dim ``bin``) and worst member."""
    ds = ds[["psi", "status", *PARAMETERS]].load()
    psi = psi_or_nan(ds)
    try:
        box = statistics.box_stats(psi)
    except ValueError:  # every member diverged: no statistics, the counts say why
        box = pd.Series({k: np.nan for k in _STATS} | {"n_outliers": 0})
    out = statistics.worst_member(ds, J_nominal)
    for k, what in _STATS.items():
        out[f"psi_{k}"] = ((), float(box[k]), {"units": "deg", "long_name": f"{what} of psi"})
    out["n_outliers"] = ((), int(box["n_outliers"]), {"units": "1", "long_name": "box outliers"})
    hist = statistics.histogram_probabilities(psi, bin_deg=bin_deg, p=p)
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


def summarize(
    members: Mapping[str, xr.Dataset],
    J_nominal,
    *,
    bin_deg: float = 0.5,
    p: float = 0.01,
    wilks_confidence: float = 0.99,
) -> xr.Dataset:
    """What the members of each case say, over the dimension ``case``.

    Parameters
    ----------
    members : mapping of case name to member Dataset (``psi``, ``status``, parameters)
    J_nominal : (3, 3) nominal inertia [kg m^2] (for the worst member's J~)
    bin_deg, p : histogram bin [deg] and one minus the DKW confidence
    wilks_confidence : confidence of the Wilks statement

    Returns
    -------
    Dataset
        Over ``case``: ``n_members``, ``n_diverged``, ``psi_<stat>`` box statistics
        [deg], ``n_outliers``, the ``worst_*`` variables of
        :func:`aocs_lib.methods.statistics.worst_member`, ``dkw_epsilon``,
        ``wilks_quantile``; over ``case, bin``: ``count``, ``probability``
        (``_lo``/``_hi``: per-bin DKW band) and ``ecdf`` (``_lo``/``_hi``), with
        ``bin_lo``/``bin_hi`` [deg]. Attrs ``wilks_text_<case>``.
    """
    cases = list(members)
    per_case = [_case_summary(members[c], J_nominal, bin_deg, p) for c in cases]
    summary = xr.concat(per_case, dim="case", join="outer", combine_attrs="override")
    summary["case"] = np.array(cases, dtype=object)
    summary["case"].attrs.update(units="1", long_name="ensemble case")
    _fill_empty_bins(summary, bin_deg)
    wilks = {}
    for c in cases:
        psi = psi_or_nan(members[c])
        top = float(np.nanmax(psi)) if np.isfinite(psi).any() else float("nan")
        wilks[c] = statistics.wilks_statement(int(psi.size), wilks_confidence, top)
    summary["wilks_quantile"] = (
        "case",
        [wilks[c]["quantile"] for c in cases],
        {
            "units": "1",
            "long_name": f"quantile of psi bounded by the ensemble maximum with "
            f"{wilks_confidence:.0%} confidence (first-order Wilks)",
        },
    )
    summary.attrs = {f"wilks_text_{c}": wilks[c]["text"] for c in cases}
    return summary


#: the series form counts ``e <= xi``, the histogram form ``e < xi``, and they compute the
#: error differently (atan2 of a sample, against a cross product with a bin edge): on the
#: same samples they may differ only by samples within this of a bound xi [deg]
ECSS_EDGE_DEG = 1e-9
#: the time-series members' series, kernel buffer included, stay below this per chunk
#: [bytes] (a 6-orbit run at a 2 s step is 2.6 MB per member)
SERIES_CHUNK_BYTES = 512 * 2**20


def _series_chunk(scenario: Scenario, chunk: int) -> int:
    """Members per simulator call for series at every RK4 step, bounded in memory."""
    from aocs_lib.sim import kernel

    per_member = (scenario.n_steps + 1) * (kernel.N_SERIES + 12) * 8
    lanes = kernel.LANES
    return int(max(lanes, min(chunk, SERIES_CHUNK_BYTES // per_member // lanes * lanes)))


def _check_ecss_forms(series, check, err, status, xi, n_samples) -> float:
    """Assert the series and histogram forms of the same samples agree (see
    :func:`time_statistics`); returns the largest difference."""
    from aocs_lib.sim.kernel import STATUS_DIVERGED

    # per member and xi: samples the two forms may count differently
    near = (np.abs(err[:, :, None] - xi[None, None, :]) <= ECSS_EDGE_DEG).sum(axis=1)
    near = near + (status == STATUS_DIVERGED)[:, None]  # the sample where it diverged
    per_member = near / n_samples
    allowed = {
        "temporal_fraction": per_member,
        "temporal_min": per_member.max(axis=0),
        "temporal_mean": per_member.mean(axis=0),
        "mixed": per_member.mean(axis=0),
        "ensemble": (near > 0).mean(axis=0),
    }
    why = (
        f"samples within {ECSS_EDGE_DEG:g} deg of xi, or where a member diverged, may count "
        "differently"
    )
    return max(
        agree(f"ECSS {k} at xi = {xi.tolist()} deg, time series vs histograms of the same "
              "samples", series[k].values, check[k].values, tol + 1e-12, why=why)
        for k, tol in allowed.items()
    )


def time_statistics(
    scenario: Scenario,
    space: ParameterSpace,
    n: int,
    seed: int,
    xi_deg: Sequence[float],
    *,
    members: xr.Dataset | None = None,
    chunk: int = ENSEMBLE_CHUNK,
    client=None,
    progress: bool = True,
) -> tuple[xr.Dataset, xr.Dataset]:
    """ECSS interpretations (ensemble, temporal, mixed) of a whole ensemble, and their check.

    The whole ensemble's come from each member's histogram of its error over every RK4
    step (``angle_histogram``, stored by :func:`aocs_lib.methods.ensemble.run`; O(bins)
    per member: 26 492 members at 0.5 deg bins take 38 MB, their time series at every 2 s
    step ~70 GB). The check: the first ``n`` members of the same ensemble (same space
    and seed, so the same draws) are run again with their time series at every RK4 step;
    the interpretations from those series inside the ψ window (every step from
    :attr:`~aocs_lib.sim.scenario.Scenario.settle_step` on;
    :func:`~aocs_lib.methods.statistics.ecss_interpretations`) and from the same members'
    histograms (:func:`~aocs_lib.methods.statistics.ecss_from_histograms`) count the same
    samples, so they must be equal up to samples within :data:`ECSS_EDGE_DEG` of a ξ and
    the sample at which a member diverged; anything more raises
    :class:`~aocs_lib.checks.CrossCheckError`.

    Parameters
    ----------
    members : Dataset, optional
        The whole ensemble over ``space`` with ``seed`` (``angle_histogram``, ``psi``);
        :func:`ensembles` passes the last case's. ``None``: the ``n`` members stand for it.

    Returns
    -------
    ecss : Dataset over ``xi`` [deg]: ``ecss_ensemble``, ``ecss_temporal_min``,
        ``ecss_temporal_mean``, ``ecss_mixed`` (the whole ensemble, from histograms);
        ``ecss_series_*`` (the ``n`` members from their series) and ``ecss_check_*`` (the
        same members from their histograms); attrs ``n_ecss`` (members behind
        ``ecss_*``), ``n_timeseries``, ``ecss_check_max_abs_diff`` (largest difference
        between ``ecss_series_*`` and ``ecss_check_*``, asserted).
    members : the time-series members (``angles`` over member, time, angle)

    Raises
    ------
    CrossCheckError
        The two forms differ by more than the samples on a bound explain.
    """
    scenario = resolve_step(scenario)
    h = scenario.step_s
    ts = ensemble.run(
        scenario,
        space,
        n,
        seed,
        timeseries=h,
        chunk=_series_chunk(scenario, chunk),
        client=client,
        progress=progress,
    ).load()
    xi = np.asarray(xi_deg, dtype=float)
    keys = ("ensemble", "temporal_min", "temporal_mean", "mixed")
    status = ts["status"].values
    window = ts["angles"].isel(time=slice(scenario.settle_step, None))  # psi's samples
    # a member whose step is too coarse meets no bound (its histogram is empty)
    window = window.where(xr.DataArray(status != STATUS_COARSE, dims="member"))
    series = statistics.ecss_interpretations(window, xi)
    check = statistics.ecss_from_histograms(ts["angle_histogram"], xi)
    err = np.abs(window).max("angle", skipna=False).transpose("member", "time").values
    diff = _check_ecss_forms(
        series, check, np.where(np.isfinite(err), err, np.inf), status, xi, scenario.psi_samples
    )
    if members is None or "angle_histogram" not in members:
        whole = check
    else:
        whole = statistics.ecss_from_histograms(members["angle_histogram"].load(), xi)
    n_whole = int(whole.sizes["member"])
    out = xr.Dataset()
    for k in keys:
        out[f"ecss_{k}"] = whole[k]
        out[f"ecss_{k}"].attrs["long_name"] += f", all {n_whole} members"
        out[f"ecss_series_{k}"] = series[k]
        out[f"ecss_series_{k}"].attrs["long_name"] += (
            f" (the first {int(n)} members, time series at every {h:g} s RK4 step)"
        )
        out[f"ecss_check_{k}"] = check[k]
        out[f"ecss_check_{k}"].attrs["long_name"] += f" (the same {int(n)} members)"
    out["xi"].attrs.update(units="deg", long_name="attitude requirement xi")
    out.attrs = {
        "n_ecss": n_whole,
        "ecss_source": "histograms of the error at every RK4 step (angle_histogram)",
        "n_timeseries": int(n),
        "timeseries_s": float(h),
        "ecss_check_max_abs_diff": diff,
    }
    return out, ts


def step_checks(scenario: Scenario, members: Mapping[str, xr.Dataset]) -> xr.Dataset:
    """The step error of each case's headline ψ: its :data:`CHECKED_MEMBERS` worst
    converged members and the member at its median, rerun at half and a quarter of the
    step (:func:`~aocs_lib.studies.common.step_check`).

    Returns
    -------
    Dataset
        Over (``case``, ``checked``): ``psi_step_error_deg`` [deg], ``checked_member``
        (the member index; -1 where a case has fewer), ``step_check_psi`` (with
        ``step_check``); over ``case``: ``worst_psi_step_error_deg`` (the worst member's)
        and ``median_psi_step_error_deg``; attrs the largest error and the tolerance.
    """
    per_case, index = [], []
    for case, ds in members.items():
        psi = psi_or_nan(ds)
        order = np.argsort(-np.where(np.isfinite(psi), psi, -np.inf), kind="stable")
        top = [int(i) for i in order[:CHECKED_MEMBERS] if np.isfinite(psi[i])]
        if np.isfinite(psi).any():
            med = float(np.nanmedian(psi))
            top.append(int(np.nanargmin(np.abs(psi - med))))
        params = ds[list(PARAMETERS)].isel(member=top).to_dataframe()[list(PARAMETERS)]
        for k in ("k_omega", "k_d", "noise_member"):  # the member reruns as it ran
            if k in ds:
                params[k] = ds[k].isel(member=top).values
        chk = step_check(scenario, params.reset_index(drop=True),
                         what=f"ensemble case {case!r} of {scenario.name!r}")
        per_case.append(chk)
        index.append(top)
    width = CHECKED_MEMBERS + 1
    pad = lambda c: c.reindex(checked=np.arange(width))  # noqa: E731
    out = xr.concat([pad(c) for c in per_case], dim="case", combine_attrs="override")
    out["case"] = np.array(list(members), dtype=object)
    out["case"].attrs.update(units="1", long_name="ensemble case")
    out["checked_member"] = (
        ("case", "checked"),
        np.array([t + [-1] * (width - len(t)) for t in index], dtype=np.int64),
        {"units": "1", "long_name": "member rerun at finer steps (the worst, then the median)"},
    )
    err = out["psi_step_error_deg"].values
    n_top = [min(CHECKED_MEMBERS, max(len(t) - 1, 0)) for t in index]
    out["worst_psi_step_error_deg"] = (
        "case", err[:, 0],
        {"units": "deg", "long_name": "estimated RK4 step error of the worst member's psi"},
    )
    out["median_psi_step_error_deg"] = (
        "case", [err[i, n] if len(index[i]) else np.nan for i, n in enumerate(n_top)],
        {"units": "deg", "long_name": "estimated RK4 step error of the median member's psi"},
    )
    attrs = dict(per_case[0].attrs)
    attrs["step_error_max_deg"] = max(c.attrs["step_error_max_deg"] for c in per_case)
    attrs["step_for_tolerance_s"] = min(c.attrs["step_for_tolerance_s"] for c in per_case)
    out.attrs = attrs
    return out


def requirement_histograms(scenario: Scenario) -> float | None:
    """The member histogram bin [deg] that ``scenario``'s requirements count (a time
    interpretation: :func:`aocs_lib.methods.requirements.needs_histograms`), else None:
    a run that feeds only ψ statistics and requirement verdicts keeps no histograms."""
    needed = requirements.needs_histograms(scenario.requirements)
    return ensemble.HISTOGRAM_DEG if needed else None


def sensitivity(scenario: Scenario, space: ParameterSpace, n: int, seed: int) -> xr.Dataset:
    """Sobol' first-order and total indices of ψ over ``space`` (Saltelli design of
    ``n * (d + 2)`` runs, 95 % bootstrap bounds); ``sobol_*`` over ``parameter``.

    With requirements in the scenario, the same runs give the indices of each one's
    response (:func:`aocs_lib.methods.requirements.violation`, e.g. ``1[psi > bound]``):
    ``requirement_sobol_first_order`` and ``requirement_sobol_total_order`` (requirement,
    parameter), NaN where no run of the design violates it (nothing to apportion), and
    ``requirement_sobol_n_violating``, the runs that do (few: the indices are rough).
    """
    reqs = scenario.requirements
    hist = requirement_histograms(scenario)

    violating = np.zeros(len(reqs), np.int64)  # runs of the design violating each

    def responses(df):
        ds = simulate(scenario, df, angle_histogram_deg=hist)
        viol = [requirements.violation(r, ds) for r in reqs]
        violating[:] += np.array([np.sum(v > 0) for v in viol], dtype=np.int64)
        return np.vstack([psi_or_nan(ds), *viol])

    sob = statistics.sobol_indices(
        responses, space, n, seed, confidence_level=0.95,
        responses=tuple(r.name for r in reqs), nonfinite="nan",
    )
    if sob.attrs["n_nonfinite"]:
        warnings.warn(
            f"Sobol' design of {scenario.name!r}: {sob.attrs['n_nonfinite']} of "
            f"{sob.attrs['n_evaluations']} runs did not converge (lost tracking or step too "
            "coarse): the Sobol' indices of psi are undefined there and are NaN",
            RuntimeWarning, stacklevel=2)
    out = xr.Dataset({f"sobol_{k}": sob[k] for k in sob.data_vars if k.startswith(
        ("first", "total"))})
    if reqs:
        for k in ("first_order", "total_order"):
            da = sob[f"response_{k}"].rename(response="requirement").drop_vars("requirement")
            out[f"requirement_sobol_{k}"] = da
            out[f"requirement_sobol_{k}"].attrs["long_name"] = (
                f"{k.replace('_', '-')} Sobol' index of the requirement's response (NaN: no "
                "run of the design violates it)")
        out["requirement_sobol_n_violating"] = (
            "requirement", violating,
            {"units": "1", "long_name": "runs of the Sobol' design violating the requirement "
             "(the indices of its response rest on them)"})
    out["parameter"] = out["parameter"].astype(object)
    out["parameter"].attrs.update(units="1", long_name="parameter name")
    out.attrs = {
        "sobol_n": int(n),
        "sobol_seed": int(seed),
        "sobol_n_evaluations": int(sob.attrs["n_evaluations"]),
        "sobol_n_nonfinite": int(sob.attrs["n_nonfinite"]),
    }
    return out


def ensembles(
    scenario: Scenario,
    cases: Mapping[str, ParameterSpace] | None = None,
    *,
    profile="paper",
    sizes: EnsembleSizes | None = None,
    seed: int = 2025,
    eps: float = 0.01,
    p: float = 0.01,
    store_dir=None,
    client=None,
    xi_deg: Sequence[float] = (5.0, 10.0, 20.0, 30.0, 40.0),
    bin_deg: float = 0.5,
    wilks_confidence: float = 0.99,
    sobol_seed: int = 7,
    progress: bool = True,
    angle_histogram_deg: float | None = ensemble.HISTOGRAM_DEG,
) -> tuple[xr.Dataset, dict[str, xr.Dataset]]:
    """Seeded ensembles of each case and their statistics (P1 §7-8).

    Runs :func:`run_cases`, :func:`summarize`, then — over the last case's space —
    :func:`time_statistics` and :func:`sensitivity`, with the sizes of ``profile``.

    Parameters
    ----------
    scenario : Scenario
    cases : mapping of name to ParameterSpace, optional
        Default ``{"all": ParameterSpace.default()}``.
    profile : str or Profile
        Sizes (``profile.ensemble``); ``sizes`` overrides them.
    seed : int
        Sample seed of every case and of the time-series members.
    eps, p : float
        DKW accuracy of the empirical CDF and one minus its confidence, both in (0, 1);
        with ``sizes.n = None`` they give the Hoeffding/DKW size (26 492 for 0.01, 0.01).
    store_dir : path, optional
        Folder of the zarr stores (:func:`store_path`); ``None``: in memory.
    client : dask.distributed.Client, optional
    xi_deg, bin_deg, wilks_confidence, sobol_seed, progress
        Requirements for the ECSS interpretations [deg], histogram bin [deg], Wilks
        confidence, Sobol' seed, progress bars.
    angle_histogram_deg : float or None
        Bin width [deg] of each member's error histogram, from which the whole
        ensemble's ECSS statistics and a requirement's time interpretations are
        counted (:func:`aocs_lib.methods.ensemble.run`); ``None`` keeps none, for a
        caller that needs neither (~5 % less kernel time, no ψ changes).

    Returns
    -------
    summary : Dataset (see :func:`summarize`) plus ``ecss_*`` over ``xi`` and
        ``sobol_*`` over ``parameter``; with requirements in the scenario, each one's
        verdict per case (``requirement_*`` over ``case, requirement``,
        :func:`aocs_lib.methods.requirements.judge`) and the Sobol' indices of its
        response (:func:`sensitivity`); attrs provenance and the sizes.
    members : dict of the member Datasets by case, plus ``"timeseries"``.

    Raises
    ------
    ValueError
        ``eps`` or ``p`` outside (0, 1), ``n < 1``, a store of another run, a Sobol'
        size that is not a power of two, no histograms where they are counted.
    """
    sizes = get_profile(profile).ensemble if sizes is None else sizes
    if angle_histogram_deg is None and (
        sizes.n_timeseries or requirement_histograms(scenario) is not None
    ):
        raise ValueError(
            "angle_histogram_deg = None, but the whole ensemble's ECSS statistics "
            f"(n_timeseries = {sizes.n_timeseries}) or a requirement's time interpretation "
            "count the members' histograms; give a bin width or set n_timeseries = 0"
        )
    scenario = resolve_step(scenario)
    cases = {"all": ParameterSpace.default()} if cases is None else dict(cases)
    n_hoeffding = hoeffding_sample_size(eps, p)
    n = n_hoeffding if sizes.n is None else sizes.n
    members = run_cases(
        scenario,
        cases,
        n,
        seed,
        store_dir=store_dir,
        chunk=sizes.chunk,
        client=client,
        progress=progress,
        angle_histogram_deg=angle_histogram_deg,
    )
    summary = summarize(
        members, scenario.inertia, bin_deg=bin_deg, p=p, wilks_confidence=wilks_confidence
    )
    steps = step_checks(scenario, members)
    summary = xr.merge([summary, steps], combine_attrs="override")
    last = list(cases)[-1]
    if scenario.requirements:
        verdicts = xr.concat([requirements.judge(scenario.requirements, members[c])
                              for c in cases], dim="case", combine_attrs="override",
                             coords="minimal", data_vars="all")
        verdicts["case"] = summary["case"]
        for k in requirements.STATED:  # the requirement's own facts: one per requirement
            verdicts[k] = verdicts[k].isel(case=0, drop=True)
        summary = xr.merge([summary, verdicts], combine_attrs="override")
    attrs = study_provenance(
        scenario,
        "statistical ensembles",
        seed=seed,
        sampler="uniform",
        n=int(n),
        n_hoeffding=int(n_hoeffding),
        eps=float(eps),
        p=float(p),
        bin_deg=float(bin_deg),
        cases=",".join(cases),
        **{f"space_{c}": ensemble.space_json(s) for c, s in cases.items()},
        **summary.attrs,
        step_s=float(scenario.step_s),
        **{k: steps.attrs[k] for k in STEP_ATTRS},
        **({"requirement_bounds": verdicts.attrs["requirement_bounds"]}
           if scenario.requirements else {}),
    )
    if sizes.n_timeseries:
        ecss, ts = time_statistics(
            scenario,
            cases[last],
            sizes.n_timeseries,
            seed,
            xi_deg,
            members=members[last],
            chunk=sizes.chunk,
            client=client,
            progress=progress,
        )
        members["timeseries"] = ts
        summary = xr.merge([summary, ecss], combine_attrs="override")
        # the same members, the same kernel, in this process: the same bits
        m = min(sizes.n_timeseries, n)
        agree("psi of the time-series members against the same members of the ensemble",
              ts["psi"].values[:m], members[last]["psi"].values[:m], 0.0,
              why="one process recomputing the same members")
        attrs.update(ecss.attrs, timeseries_case=last, timeseries_psi_matches_ensemble=1)
    if sizes.sobol_n:
        sob = sensitivity(scenario, cases[last], sizes.sobol_n, sobol_seed)
        summary = xr.merge([summary, sob], combine_attrs="override")
        attrs.update(sob.attrs, sobol_case=last)
    summary.attrs = attrs
    return summary, members
