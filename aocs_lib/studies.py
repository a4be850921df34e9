"""The P1 studies the notebooks run: nodal corner sweep, statistical ensembles, PSO worst case.

Each function takes a :class:`~aocs_lib.scenario.Scenario` and a
:class:`~aocs_lib.perturbations.ParameterSpace` and returns an ``xarray.Dataset`` whose
variables carry ``units`` and ``long_name``, whose attrs carry provenance (scenario JSON,
seed, sampler, package version, git revision) and P1's printed values (``P1_*`` attrs,
from ``data/reference_values.json``), and in which every P1 table appears as three
variables ``tableN_ours``, ``tableN_paper``, ``tableN_abs_diff`` over a dimension
``tableN_row`` (the quantity names of :func:`aocs_lib.analysis.worst_member_table`).

- :func:`corner_sweep` — all ``2**dim`` corners (P1 §8, table 3) plus the 2-level
  factorial main effects and two-factor interactions of ψ (beyond P1);
- :func:`ensembles` — the two Hoeffding-sized ensembles of P1 §8 (δρ = 1.25 fixed,
  six parameters; δρ random, seven), table 4, box-plot statistics (fig. 6), histogram
  probabilities with the DKW band (fig. 7), the Wilks statement, the three ECSS
  interpretations (from a smaller time-series ensemble) and Sobol' indices (beyond P1);
- :func:`pso_worst_case` — the swarm maximising ψ (P1 §6, tables 5 and 6), the whole
  swarm simulated as one batch per iteration.

All studies use the scenario's noise setting; with the default common random numbers
ψ is a deterministic function of the parameters, which is what makes corners, ensemble
members and swarm particles comparable (SPEC §4.4).
"""

from __future__ import annotations

import json
import shutil
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from . import analysis, ensemble, io, pso
from .io import provenance
from .perturbations import ParameterSpace, hoeffding_sample_size
from .scenario import DATA_DIR, Scenario
from .simulate import simulate

__all__ = [
    "CASES",
    "combine_cases",
    "corner_sweep",
    "ensembles",
    "paper_reference",
    "paper_space",
    "pso_worst_case",
    "label_tables",
    "table_frame",
    "write_netcdf",
]

#: the two P1 cases, keyed as in reference_values.json
CASES = ("six_params", "seven_params")

_TABLE_UNITS = "per row: psi_deg, dphi*_deg in deg; J_pert[i,j] in kg m^2; others 1"


def paper_reference() -> dict:
    """P1's printed values (``data/reference_values.json``, section ``P1``)."""
    return json.loads((DATA_DIR / "reference_values.json").read_text())["P1"]


def paper_space(angle_bound_deg: float = 5.0, drho: float | None = None) -> ParameterSpace:
    """P1 eq. (20) space, optionally with other angle bounds or δρ fixed.

    Parameters
    ----------
    angle_bound_deg : float
        Half-range of ``dphi1_deg..dphi3_deg`` [deg] (P1: 5). ``0.0873`` is what P1's
        table 3 J̃ implies (5° converted to radians twice, ``5·π/180`` read as degrees).
    drho : float, optional
        Fix δρ at this value (P1's six-parameter cases: 1.25).
    """
    if not (np.isfinite(angle_bound_deg) and angle_bound_deg > 0):
        raise ValueError(f"angle_bound_deg = {angle_bound_deg} must be > 0 [deg]")
    base = ParameterSpace.paper()
    a = float(angle_bound_deg)
    bounds = tuple(
        (-a, a) if name.startswith("dphi") else b
        for name, b in zip(base.names, base.bounds, strict=True)
    )
    space = ParameterSpace(base.names, bounds, base.units, {}, base.long_names, base.nominal_values)
    return space if drho is None else space.fix(drho=drho)


def case_of(space: ParameterSpace) -> str:
    """``"six_params"`` when δρ is fixed, else ``"seven_params"`` (P1's two cases)."""
    return "six_params" if "drho" in space.fixed_values else "seven_params"


# ---------------------------------------------------------------------------- tables
def table_frame(ds: xr.Dataset, table: str) -> pd.DataFrame:
    """A table stored by a study as a DataFrame ``quantity, ours, paper, abs_diff``."""
    row = f"{table}_row"
    return pd.DataFrame(
        {
            "quantity": ds[row].values.astype(str),
            "ours": ds[f"{table}_ours"].values,
            "paper": ds[f"{table}_paper"].values,
            "abs_diff": ds[f"{table}_abs_diff"].values,
        }
    )


def _table_vars(table: str, comp: pd.DataFrame, what: str) -> xr.Dataset:
    """``compare_with_paper`` output → three variables over ``{table}_row``."""
    row = f"{table}_row"
    num = lambda s: pd.to_numeric(s, errors="coerce").to_numpy(float)  # noqa: E731
    ds = xr.Dataset(
        {
            f"{table}_ours": (row, num(comp["ours"])),
            f"{table}_paper": (row, num(comp["paper"])),
            f"{table}_abs_diff": (row, num(comp["abs_diff"])),
        },
        coords={row: comp["quantity"].astype(str).to_numpy().astype(object)},
    )
    ds[f"{table}_ours"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: ours")
    ds[f"{table}_paper"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: P1 printed")
    ds[f"{table}_abs_diff"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: ours - P1")
    ds[row].attrs.update(units="1", long_name=f"row of {table}")
    return ds


def _worst_table(ds, scenario, table, paper_entry, what):
    """Worst member beside P1's; all NaN (``member = -1``) when no member converged."""
    paper = analysis.paper_worst_values(paper_entry)
    try:
        ours = analysis.worst_member_table(ds, scenario.inertia)
    except ValueError:
        if "psi" in ds and np.isfinite(np.where(ds["status"].values == 0, 1, np.nan)).any():
            raise
        n = int(ds["psi"].size)
        ours = pd.Series(
            {k: np.nan for k in paper} | {"member": -1, "n_members": n, "n_diverged": n}
        )
    comp = analysis.compare_with_paper(ours.to_dict(), paper)
    return _table_vars(table, comp, what), ours


def _ref_attrs(prefix: str, entry: Mapping) -> dict:
    out = {f"{prefix}": json.dumps(entry)}
    if "psi_deg" in entry:
        out[f"{prefix}_psi_deg"] = float(entry["psi_deg"])
    return out


def _params_frame(space: ParameterSpace, x: np.ndarray, index: str = "member") -> pd.DataFrame:
    """Rows of the free parameters ``x`` (m, dim) → full parameter DataFrame."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    fixed = space.fixed_values
    free = list(space.free_names)
    cols = {
        name: (np.full(len(x), fixed[name]) if name in fixed else x[:, free.index(name)])
        for name in space.names
    }
    return pd.DataFrame(cols, index=pd.RangeIndex(len(x), name=index))


def _space_attrs(space: ParameterSpace) -> dict:
    return {
        "space": ensemble.space_json(space),
        "free_parameters": ",".join(space.free_names),
        "n_free": space.dim,
    }


# ---------------------------------------------------------------------------- corners
def corner_sweep(scenario: Scenario, space: ParameterSpace | None = None) -> xr.Dataset:
    """All ``2**dim`` nodal points of the parameter box (P1 §8, table 3).

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace, optional
        Default :func:`paper_space` (7 free parameters → 128 corners).

    Returns
    -------
    Dataset
        Dimension ``corner``: the parameters, ``psi`` [deg] and its per-axis parts,
        ``status``; ``psi_nominal`` (the unperturbed spacecraft, SPEC: well below the
        worst corner); table 3 (``table3_ours/paper/abs_diff`` over ``table3_row``:
        worst ψ, its parameters, δJ and J̃; ``worst_corner``); the factorial effects
        ``main_effect`` (parameter) and ``interaction`` (parameter, parameter_2) of ψ
        [deg] and ``psi_corner_mean`` — absent, with attr ``factorial_note``, if a
        corner diverged (an incomplete factorial has no effects).

    Notes
    -----
    P1 table 3's J̃ is reproduced only with axis misalignments of ≈0.087° (5° converted
    to radians twice), i.e. P1's corner sweep effectively had no misalignment; run
    this also with ``paper_space(angle_bound_deg=0.0873)`` to compare like for like.

    References
    ----------
    P1 §8 and table 3; Box, Hunter & Hunter (2005) ch. 5 (factorial effects).
    """
    space = paper_space() if space is None else space
    corners = space.corners()
    sim = simulate(scenario, corners).rename(member="corner")
    sim = sim.assign_coords(corner=np.arange(len(corners)))
    sim["corner"].attrs.update(
        units="1", long_name="corner index (binary: bit set = upper bound, first free slowest)"
    )
    ref = paper_reference()
    tab, ours = _worst_table(sim, scenario, "table3", ref["table3"], "P1 table 3 (worst corner)")
    nominal = simulate(scenario, space.nominal())
    out = xr.merge([sim, tab], combine_attrs="override")
    out["psi_nominal"] = (
        (),
        float(nominal["psi"][0]),
        {"units": "deg", "long_name": "psi of the unperturbed spacecraft (dJ = 0, drho = 1)"},
    )
    out["worst_corner"] = ((), int(ours["member"]), {"units": "1", "long_name": "worst corner"})
    attrs = provenance(
        scenario,
        study="nodal boundary sweep (P1 §8, table 3)",
        seed=scenario.seed,
        noise=scenario.noise,
        sampler="corners",
        n_corners=len(corners),
        angle_bound_deg=float(space.bounds_of("dphi1_deg")[1]),
        **_space_attrs(space),
        **_ref_attrs("P1_table3", ref["table3"]),
        P1_note=(
            "P1 table 3 J_pert is reproduced only with 5 deg converted to radians twice "
            "(~0.087 deg): P1's corner sweep effectively had almost no axis misalignment"
        ),
    )
    try:
        fe = analysis.factorial_effects(sim, response="psi")
    except ValueError as exc:  # a diverged corner: keep the sweep, say why effects are absent
        attrs["factorial_note"] = str(exc)
    else:
        fe = fe.rename({"mean": "psi_corner_mean"})
        for c in ("parameter", "parameter_2"):
            fe[c] = fe[c].astype(object)
            fe[c].attrs.update(units="1", long_name="parameter name")
        out = xr.merge([out, fe], combine_attrs="override")
    out.attrs = attrs
    return out


# ---------------------------------------------------------------------------- ensembles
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
    ds = ds[["psi", "status", *ParameterSpace.paper().names]].load()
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


# ---------------------------------------------------------------------------- PSO
def pso_worst_case(
    scenario: Scenario,
    space: ParameterSpace,
    n_particles: int,
    max_iter: int,
    seed: int,
    *,
    tol: float = 1e-4,
    patience: int = 10,
    radius: float = 0.05,
    schedule: pso.Schedule | None = None,
    restarts: int = 1,
    progress: bool = True,
) -> xr.Dataset:
    """Worst ψ over ``space`` by particle swarm (P1 §6, tables 5-6).

    The objective is ψ of the batched simulator: each iteration simulates the whole
    swarm in one :func:`~aocs_lib.simulate.simulate` call. A diverged particle gives
    NaN, which the swarm treats as the worst value for itself (never preferred) and
    counts in ``n_nonfinite``.

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace
        Search box: its free parameters (P1: δρ fixed at 1.25 with 24 particles, or all
        seven with 35), 150 iterations.
    n_particles, max_iter, seed, tol, patience, radius, schedule
        Passed to :func:`aocs_lib.pso.maximize`.
    restarts : int
        Independent swarms with seeds ``seed, seed + 1, ...``; the best is kept (its
        history and table 5), every swarm's best ψ and evaluations are stored
        (``restart_*`` over ``restart``). A single swarm with P1's settings can stop
        early on a local maximum of the rugged ψ landscape; restarts are the cheap cure.

    Returns
    -------
    Dataset
        The swarm history (``position`` (iteration, particle, parameter), ``value``,
        ``best_value`` [deg], coefficients); ``psi_worst`` [deg], ``x_worst``
        (parameter), ``n_iterations``, ``n_evaluations`` (``n_particles * (nit + 1)``,
        initial swarm included; P1 counts ``n_particles * nit``), ``n_nonfinite``,
        ``stop_reason``; table 5 and table 6 (``table5_*``, ``table6_*``).
    """
    free = space.free_names
    bounds = [space.bounds_of(k) for k in free]

    def objective(x):
        return _psi_or_nan(simulate(scenario, _params_frame(space, x)))

    if isinstance(restarts, bool) or int(restarts) != restarts or restarts < 1:
        raise ValueError(f"restarts = {restarts} must be an integer >= 1")
    results = [
        pso.maximize(
            objective,
            bounds,
            n_particles=n_particles,
            max_iter=max_iter,
            seed=seed + r,
            tol=tol,
            patience=patience,
            radius=radius,
            schedule=schedule,
            names=list(free),
            progress=progress,
        )
        for r in range(int(restarts))
    ]
    best_r = int(np.argmax([r.fun if np.isfinite(r.fun) else -np.inf for r in results]))
    res = results[best_r]
    case = case_of(space)
    ref = paper_reference()
    best = simulate(scenario, _params_frame(space, res.x))
    tab6, _ = _worst_table(best, scenario, "table6", ref["table6"][case], "P1 table 6 (PSO)")
    ours5 = {
        "max_iter": int(max_iter),
        "n_particles": int(n_particles),
        "iterations_at_stop": int(res.nit),
        "evaluations": int(res.nfev),
    }
    p5 = {k: v for k, v in ref["table5"][case].items() if k in ours5}
    tab5 = _table_vars("table5", analysis.compare_with_paper(ours5, p5), "P1 table 5 (PSO runs)")
    tab5["table5_ours"].attrs["units"] = "1"
    for v in ("table5_paper", "table5_abs_diff"):
        tab5[v].attrs["units"] = "1"

    hist = res.history.copy()
    hist_attrs = dict(hist.attrs)
    hist.attrs = {}
    units = {
        "position": "per parameter (see parameter units)",
        "value": "deg",
        "best_value": "deg",
        "best_position": "per parameter (see parameter units)",
        "c_in": "1",
        "c_cog": "1",
        "c_soc": "1",
        "lower": "per parameter",
        "upper": "per parameter",
    }
    for k, u in units.items():
        hist[k].attrs["units"] = u
    hist["parameter"] = hist["parameter"].astype(object)
    for c, ln in (("iteration", "PSO iteration (0 = initial swarm)"), ("particle", "particle")):
        hist[c].attrs.update(units="1", long_name=ln)
    hist["parameter"].attrs.update(units="1", long_name="parameter name")
    out = xr.merge([hist, tab5, tab6], combine_attrs="override")
    out["psi_worst"] = ((), float(res.fun), {"units": "deg", "long_name": "worst psi found"})
    out["x_worst"] = (
        "parameter",
        np.asarray(res.x, dtype=float),
        {"units": "per parameter", "long_name": "parameters of the worst psi"},
    )
    out["n_iterations"] = ((), int(res.nit), {"units": "1", "long_name": "iterations at stop"})
    out["n_evaluations"] = (
        (),
        int(res.nfev),
        {"units": "1", "long_name": "objective evaluations (initial swarm included)"},
    )
    out["n_nonfinite"] = ((), int(res.n_nonfinite), {"units": "1", "long_name": "NaN values"})
    rr = {"long_name": "independent swarm (seed + restart)", "units": "1"}
    out["restart_psi_worst"] = (
        "restart",
        [float(r.fun) for r in results],
        {"units": "deg", "long_name": "best psi of each swarm"},
    )
    out["restart_n_iterations"] = (
        "restart",
        [int(r.nit) for r in results],
        {"units": "1", "long_name": "iterations at stop of each swarm"},
    )
    out["restart_n_evaluations"] = (
        "restart",
        [int(r.nfev) for r in results],
        {"units": "1", "long_name": "evaluations of each swarm"},
    )
    out = out.assign_coords(restart=("restart", np.arange(len(results)), rr))
    out["best_restart"] = ((), best_r, {"units": "1", "long_name": "swarm kept"})
    out["stop_reason"] = ((), str(res.stop_reason), {"units": "1", "long_name": "why it stopped"})
    parameter_units = [space.units_of(k) for k in free]
    out["parameter_units"] = (
        "parameter",
        np.array(parameter_units, dtype=object),
        {"units": "1", "long_name": "unit of each parameter"},
    )
    attrs = provenance(
        scenario,
        study=f"PSO worst case (P1 §6, tables 5-6), {case}",
        case=case,
        seed=int(seed),
        noise=scenario.noise,
        sampler="pso",
        restarts=int(restarts),
        **_space_attrs(space),
        **{f"pso_{k}": v for k, v in hist_attrs.items() if k not in ("seed",)},
        **_ref_attrs(f"P1_table5_{case}", ref["table5"][case]),
        **_ref_attrs(f"P1_table6_{case}", ref["table6"][case]),
    )
    out.attrs = {k: (v if isinstance(v, int | float | str) else str(v)) for k, v in attrs.items()}
    return out


# ---------------------------------------------------------------------------- output
def combine_cases(datasets: Mapping[str, xr.Dataset], dim: str = "case") -> xr.Dataset:
    """Stack study Datasets of several cases along ``dim`` (outer join, NaN padded).

    Attrs that agree are kept; the rest are kept per case as ``<case>:<attr>``;
    ``created`` is always set at the top (the latest of the cases).
    """
    labels = list(datasets)
    dss = list(datasets.values())
    out = xr.concat(
        dss,
        dim=dim,
        join="outer",
        combine_attrs="override",
        coords="minimal",
        compat="override",
        data_vars="all",
    )
    out[dim] = np.array(labels, dtype=object)
    out[dim].attrs.update(units="1", long_name="study case")
    common = dict(dss[0].attrs)
    for ds in dss[1:]:
        common = {k: v for k, v in common.items() if k in ds.attrs and ds.attrs[k] == v}
    attrs = dict(common)
    for label, ds in zip(labels, dss, strict=True):
        attrs.update({f"{label}:{k}": v for k, v in ds.attrs.items() if k not in common})
    created = [str(ds.attrs["created"]) for ds in dss if "created" in ds.attrs]
    if created:  # cases finished in different seconds: the whole Dataset is as new as the last
        attrs["created"] = max(created)
    out.attrs = attrs
    return out


def label_tables(ds: xr.Dataset) -> xr.Dataset:
    """Mark each ``tableN_ours`` with ``paper_label`` / ``paper_value`` (for the report)."""
    for name in list(ds.data_vars):
        if name.startswith("table") and name.endswith("_ours"):
            table = name[: -len("_ours")]
            ds[name].attrs["paper_label"] = f"P1 table {table[len('table') :]}"
            ds[name].attrs["paper_value"] = np.ravel(ds[f"{table}_paper"].values).astype(float)
    return ds


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write a study Dataset (tables labelled for the report) as netCDF-4 (SPEC §7)."""
    return io.write_netcdf(label_tables(ds.copy()), path)
