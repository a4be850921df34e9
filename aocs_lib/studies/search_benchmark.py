"""Which optimiser finds the worst case in the fewest simulations: a benchmark in the
spirit of the ARCH-COMP falsification category (FalStar, Breach).

Every optimiser configuration (:func:`configurations`) runs once per seed with the
largest budget, *anytime*: its best ψ after ``b`` simulations is its result at budget
``b``, so one run gives every smaller budget. Over all runs of a case the largest ψ
ever seen is the *best-known worst case* ψ*; per case, configuration and budget the
benchmark reports the distribution of the best ψ over seeds, the fraction of seeds
within ``tol`` (1 %) of ψ* (best ψ >= (1 - tol) ψ*), and the simulations and wall time
each seed needed to get there.

Command line (the notebook ``06_worst_case_search`` runs the same functions)::

    python -m aocs_lib search-benchmark --scenario drobysheva2025 \\
        --budgets 100 300 1000 3000 --seeds 20 --out results/search_benchmark.nc

The study knows no paper: the caller passes the cases and a paper's swarm sizes (the
command line takes them from :mod:`aocs_lib.papers` for a paper's scenario).

References
----------
Ernst et al., ARCH-COMP 2021 Category Report: Falsification (EPiC Series in
Computing 80, 2021): success rate and simulations to falsify per tool;
Zhang, Ernst, Sedwards, Arcaini, Hasuo (2018), "Two-layered falsification of hybrid
systems guided by Monte Carlo tree search" (FalStar); Donzé (2010), Breach (CMA-ES).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import xarray as xr

from aocs_lib.io import open_netcdf, provenance, write_netcdf
from aocs_lib.methods import pso
from aocs_lib.methods import search as search_mod
from aocs_lib.profiles import ENSEMBLE_CHUNK
from aocs_lib.progress import tqdm
from aocs_lib.sim.simulate import simulate_psi
from aocs_lib.space import ParameterSpace

__all__ = [
    "Configuration",
    "combine",
    "configurations",
    "print_table",
    "run_benchmark",
    "run_case",
    "summarize",
]

#: seeds are ``seed0, seed0 + 1, ...``
DEFAULT_SEED0 = 0


@dataclass(frozen=True)
class Configuration:
    """One optimiser with its settings, as the benchmark names it.

    Attributes
    ----------
    label : str
        Name in the benchmark (``"pso_p1"``, ``"cmaes"``, ...).
    method : str
        Key of :data:`aocs_lib.methods.search.OPTIMIZERS`.
    options : mapping
        Settings passed to :func:`aocs_lib.methods.search.search`.
    description : str
        What differs from the optimiser's defaults.
    """

    label: str
    method: str
    options: Mapping = field(default_factory=lambda: MappingProxyType({}))
    description: str = ""


def configurations(paper_sizes=None) -> dict[str, Configuration]:
    """The configurations compared: every optimiser of
    :data:`~aocs_lib.methods.search.OPTIMIZERS` at its defaults, plus the swarm with a
    paper's settings when ``paper_sizes`` is given.

    Parameters
    ----------
    paper_sizes : WorstCaseSizes, optional
        A paper's swarm sizes (``aocs_lib.papers.p1.profile("paper").worst_case``: P1
        table 5, 24 particles for 6 free parameters and 35 for 7, 150 iterations); adds
        ``"pso_p1"``.
    """
    out = {}
    if paper_sizes is not None:
        particles = {d: pso.swarm_size(d, paper_sizes.n_particles) for d in range(1, 13)}
        out["pso_p1"] = Configuration(
            "pso_p1",
            "pso",
            MappingProxyType(
                {"n_particles": MappingProxyType(particles), "max_iter": int(paper_sizes.max_iter)}
            ),
            f"the paper's swarm: {particles[6]} particles (6 free), {particles[7]} (7 free), "
            f"{paper_sizes.max_iter} iterations, restarted on convergence",
        )
    for name, opt in search_mod.OPTIMIZERS.items():
        out[name] = Configuration(name, name, MappingProxyType({}), opt.description)
    return out


def _objective(scenario, space):
    """ψ [deg] of the rows of ``x`` (the free parameters of ``space``), NaN for a lost
    member: the one place the benchmark calls the simulator."""

    def psi(x):
        return simulate_psi(scenario, space.values(x), space.names)

    return psi


def run_case(
    scenario,
    space: ParameterSpace,
    configs: Mapping[str, Configuration],
    *,
    budget: int,
    seeds: Sequence[int],
    progress: bool = True,
    lockstep: bool = True,
    chunk: int = ENSEMBLE_CHUNK,
) -> xr.Dataset:
    """Every configuration over every seed on one space, each run to ``budget``.

    With ``lockstep`` (the default) every run is an
    :class:`~aocs_lib.methods.search.AskTell` search and all of them advance together
    (:func:`~aocs_lib.methods.search.run_together`): each round, the populations of
    every running search go to the simulator in one call (at most ``chunk`` members a
    call). Each run's history is the one it has alone (``lockstep=False``: one search
    after another), row for row; only ``wall_s`` differs, which counts the run's own
    optimiser time and its share of each simulator call. A deterministic optimiser
    (DIRECT) runs once; its run stands for every seed.

    Returns
    -------
    Dataset
        Over (``optimizer``, ``seed``, ``simulation``): ``best_so_far`` [deg] (held
        constant after a run that ended before the budget), ``wall_s`` [s]; over
        (``optimizer``, ``seed``): ``psi_best`` [deg], ``n_simulations``; over
        (``optimizer``, ``seed``, ``parameter``): ``x_best``.
    """
    fun = _objective(scenario, space)
    free = list(space.free_names)
    bounds = [space.bounds_of(k) for k in free]
    n_opt, n_seed = len(configs), len(seeds)
    best = np.full((n_opt, n_seed, budget), np.nan)
    wall = np.full((n_opt, n_seed, budget), np.nan)
    psi_best = np.full((n_opt, n_seed), np.nan)
    x_best = np.full((n_opt, n_seed, len(free)), np.nan)
    n_sim = np.zeros((n_opt, n_seed), dtype=int)
    runs = [
        (i, j, cfg, int(seed))
        for i, cfg in enumerate(configs.values())
        for j, seed in enumerate(seeds)
        if j == 0 or not search_mod.OPTIMIZERS[cfg.method].deterministic
    ]
    kw = {"budget": budget, "names": free}
    if lockstep:
        results = search_mod.run_together(
            fun,
            [
                search_mod.AskTell(
                    bounds, method=c.method, seed=seed, options=dict(c.options), **kw
                )
                for _, _, c, seed in runs
            ],
            progress=progress,
            desc=f"benchmark, {space.dim} free",
            chunk=chunk,
        )
    else:
        bar = tqdm(total=len(runs), disable=not progress, desc="benchmark", unit="run")
        results = []
        for _, _, c, seed in runs:
            results.append(
                search_mod.search(
                    fun, bounds, method=c.method, seed=seed, options=dict(c.options), **kw
                )
            )
            bar.update(1)
        bar.close()
    for (i, j, _, _), r in zip(runs, results, strict=True):
        h = r.history
        n = r.n_simulations
        best[i, j, :n] = h["best_so_far"].values
        wall[i, j, :n] = h["wall_s"].values
        if 0 < n < budget:  # ended on its own: its best stays what it was
            best[i, j, n:] = best[i, j, n - 1]
        psi_best[i, j], x_best[i, j], n_sim[i, j] = r.fun, r.x, n
    for i, cfg in enumerate(configs.values()):  # a deterministic run stands for every seed
        if search_mod.OPTIMIZERS[cfg.method].deterministic:
            best[i, 1:], wall[i, 1:] = best[i, 0], wall[i, 0]
            psi_best[i, 1:], x_best[i, 1:], n_sim[i, 1:] = psi_best[i, 0], x_best[i, 0], n_sim[i, 0]
    units = [space.units_of(k) for k in free]
    ds = xr.Dataset(
        {
            "best_so_far": (
                ("optimizer", "seed", "simulation"),
                best,
                {"units": "deg", "long_name": "best psi after this many simulations"},
            ),
            "wall_s": (
                ("optimizer", "seed", "simulation"),
                wall,
                {
                    "units": "s",
                    "long_name": "seconds the run had spent up to this simulation (its "
                    "optimiser and its share of the simulator calls)",
                },
            ),
            "psi_best": (
                ("optimizer", "seed"),
                psi_best,
                {"units": "deg", "long_name": "best psi of the run"},
            ),
            "n_simulations": (
                ("optimizer", "seed"),
                n_sim,
                {"units": "1", "long_name": "simulations the run used"},
            ),
            "x_best": (
                ("optimizer", "seed", "parameter"),
                x_best,
                {"units": "see parameter_units", "long_name": "parameters of psi_best"},
            ),
            "parameter_units": (
                "parameter",
                np.array(units, dtype=object),
                {"units": "1", "long_name": "unit of each parameter"},
            ),
            "lower": (
                "parameter",
                np.array([b[0] for b in bounds]),
                {"units": "see parameter_units", "long_name": "lower bound"},
            ),
            "upper": (
                "parameter",
                np.array([b[1] for b in bounds]),
                {"units": "see parameter_units", "long_name": "upper bound"},
            ),
        },
        coords={
            "optimizer": (
                "optimizer",
                np.array(list(configs), dtype=object),
                {"units": "1", "long_name": "optimiser configuration"},
            ),
            "seed": ("seed", np.asarray(seeds, dtype=int), {"units": "1", "long_name": "seed"}),
            "simulation": (
                "simulation",
                np.arange(1, budget + 1),
                {"units": "1", "long_name": "simulations spent"},
            ),
            "parameter": (
                "parameter",
                np.array(free, dtype=object),
                {"units": "1", "long_name": "parameter name"},
            ),
        },
    )
    ds["description"] = (
        "optimizer",
        np.array([c.description for c in configs.values()], dtype=object),
        {"units": "1", "long_name": "settings of the configuration"},
    )
    ds["corner_starts"] = (
        "optimizer",
        np.array([int(search_mod.OPTIMIZERS[c.method].corner_starts) for c in configs.values()]),
        {"units": "1", "long_name": "1: starts from the 2^d corners"},
    )
    return ds


_BUDGET_ATTRS = {"units": "1", "long_name": "budget [simulations]"}


def summarize(ds: xr.Dataset, budgets: Sequence[int], tol: float = 0.01) -> xr.Dataset:
    """The benchmark's table: per case, configuration and budget.

    Parameters
    ----------
    ds : Dataset
        :func:`run_case` output, stacked over ``case`` (or one case).
    budgets : sequence of int
        Budgets to report, each <= the runs' budget [simulations].
    tol : float
        Relative distance to the best-known worst case counted as found (0.01: 1 %).

    Returns
    -------
    Dataset
        ``psi_star`` [deg] (best-known worst case: the largest ψ of every run) and
        ``x_star`` (its parameters) per case; over (case, optimizer, budget):
        ``psi_median``, ``psi_q25``, ``psi_q75``, ``psi_min`` [deg], ``frac_within``
        (fraction of seeds with best ψ >= (1 - tol) ψ*), ``sims_to_reach_median``
        (median over the seeds that reached it within the budget) and
        ``wall_to_reach_median`` [s], ``n_seeds``.
    """
    budgets = [int(b) for b in budgets]
    n_max = int(ds.sizes["simulation"])
    bad = [b for b in budgets if not 1 <= b <= n_max]
    if bad:
        raise ValueError(f"budgets {bad} outside the runs' 1..{n_max} simulations")
    if not 0.0 <= tol < 1.0:
        raise ValueError(f"tol = {tol!r}; expected a fraction in [0, 1)")
    one = "case" not in ds.dims
    if one:
        ds = ds.expand_dims(case=["case"])
    psi_best = ds["psi_best"].where(np.isfinite(ds["psi_best"]))
    flat = psi_best.stack(run=("optimizer", "seed"))
    k = flat.fillna(-np.inf).argmax("run")
    psi_star = flat.max("run")
    xb = ds["x_best"].stack(run=("optimizer", "seed"))
    x_star = xb.isel(run=k).drop_vars(["run", "optimizer", "seed"], errors="ignore")
    where_star = flat["run"].values[k.values]
    target = (1.0 - tol) * psi_star
    at = ds["best_so_far"].sel(simulation=budgets).rename(simulation="budget")
    reached = ds["best_so_far"] >= target
    first = reached.argmax("simulation")  # 0-based index of the first simulation at target
    ever = reached.any("simulation")
    sims_to = (first + 1).where(ever)
    wall_to = ds["wall_s"].isel(simulation=first.where(ever, 0)).where(ever)
    rows = {}
    for b in budgets:
        ok = sims_to <= b
        rows[b] = (
            sims_to.where(ok).median("seed"),
            wall_to.where(ok).median("seed"),
        )
    out = xr.Dataset(
        coords={
            "case": ds["case"],
            "optimizer": ds["optimizer"],
            "budget": ("budget", budgets, _BUDGET_ATTRS),
            "parameter": ds["parameter"],
        }
    )
    deg = {"units": "deg"}
    out["psi_star"] = psi_star.assign_attrs(
        **deg, long_name="best-known worst case (largest psi of every run)"
    )
    out["x_star"] = x_star.assign_attrs(
        units="see parameter_units", long_name="parameters of the best-known worst case"
    )
    out["star_found_by"] = (
        "case",
        np.array([f"{o} seed {s}" for o, s in where_star], dtype=object),
        {"units": "1", "long_name": "run that found the best-known worst case"},
    )
    q = at.quantile([0.25, 0.5, 0.75], "seed")
    out["psi_median"] = q.sel(quantile=0.5, drop=True).assign_attrs(
        **deg, long_name="median over seeds of the best psi within the budget"
    )
    out["psi_q25"] = q.sel(quantile=0.25, drop=True).assign_attrs(
        **deg, long_name="lower quartile over seeds of the best psi"
    )
    out["psi_q75"] = q.sel(quantile=0.75, drop=True).assign_attrs(
        **deg, long_name="upper quartile over seeds of the best psi"
    )
    out["psi_min"] = at.min("seed").assign_attrs(**deg, long_name="worst seed's best psi")
    out["frac_within"] = (
        (at >= target)
        .mean("seed")
        .assign_attrs(units="1", long_name=f"fraction of seeds within {100 * tol:g} % of psi_star")
    )
    out["sims_to_reach_median"] = (
        xr.concat([rows[b][0] for b in budgets], "budget")
        .assign_coords(budget=budgets)
        .transpose("case", "optimizer", "budget")
        .assign_attrs(
            units="1",
            long_name=f"median simulations to reach {100 * tol:g} % of psi_star "
            "(seeds that reached it within the budget)",
        )
    )
    out["wall_to_reach_median"] = (
        xr.concat([rows[b][1] for b in budgets], "budget")
        .assign_coords(budget=budgets)
        .transpose("case", "optimizer", "budget")
        .assign_attrs(
            units="s",
            long_name=f"median wall time to reach {100 * tol:g} % of psi_star "
            "(seeds that reached it within the budget)",
        )
    )
    out["budget"].attrs.update(_BUDGET_ATTRS)  # the variables above carried bare budgets
    out["n_seeds"] = ((), int(ds.sizes["seed"]), {"units": "1", "long_name": "seeds per cell"})
    out["tol"] = (
        (),
        float(tol),
        {"units": "1", "long_name": "relative distance to psi_star counted as found"},
    )
    if one:
        out = out.isel(case=0, drop=True)
    return out


def run_benchmark(
    scenario,
    cases: Mapping[str, ParameterSpace],
    *,
    budgets: Sequence[int] = (100, 300, 1000, 3000),
    seeds: int | Sequence[int] = 20,
    optimizers: Sequence[str] | None = None,
    paper_sizes=None,
    tol: float = 0.01,
    parts_dir=None,
    progress: bool = True,
) -> xr.Dataset:
    """The whole benchmark: every case x configuration x seed, and its table.

    Parameters
    ----------
    scenario : Scenario
    cases : mapping of label to ParameterSpace
        The spaces (e.g. ``p1.cases()``: six and seven free parameters).
    budgets : sequence of int
        Budgets to report; the runs go to the largest.
    seeds : int or sequence of int
        Number of seeds (``0 .. seeds - 1``) or the seeds themselves.
    optimizers : sequence of str, optional
        Labels of :func:`configurations` to run (default all).
    paper_sizes : WorstCaseSizes, optional
        A paper's swarm sizes, for ``"pso_p1"``.
    tol : float
        See :func:`summarize`.
    parts_dir : path, optional
        Folder for one netCDF per case, reused when its settings match (a long run
        resumes case by case).

    Returns
    -------
    Dataset
        :func:`run_case` over ``case`` merged with :func:`summarize`, provenance attrs.
    """
    seeds = (
        list(range(DEFAULT_SEED0, DEFAULT_SEED0 + seeds))
        if isinstance(seeds, int)
        else [int(s) for s in seeds]
    )
    if not seeds:
        raise ValueError("seeds is empty; expected at least one seed")
    budgets = sorted(int(b) for b in budgets)
    if not budgets or budgets[0] < 1:
        raise ValueError(f"budgets = {budgets}; expected positive integers")
    allc = configurations(paper_sizes)
    labels = list(allc) if optimizers is None else list(optimizers)
    unknown = [o for o in labels if o not in allc]
    if unknown:
        raise ValueError(f"unknown optimiser(s) {unknown}; expected some of {tuple(allc)}")
    configs = {k: allc[k] for k in labels}
    for label, space in cases.items():  # fail before any run: a budget below a population
        for c in configs.values():
            pop = search_mod.OPTIMIZERS[c.method].population(space.dim, **dict(c.options))
            if budgets[-1] < pop:
                raise ValueError(
                    f"budget {budgets[-1]} is smaller than one population of "
                    f"{c.label!r} in case {label!r} ({pop}); expected >= {pop}"
                )
    per_case = {}
    t0 = time.perf_counter()
    for label, space in cases.items():
        part = None if parts_dir is None else Path(parts_dir) / f"{label}.nc"
        key = f"{scenario.digest()}|{space}|{labels}|{seeds}|{budgets[-1]}"
        if part is not None and part.exists():
            old = open_netcdf(part).load()
            if old.attrs.get("part_key") == key:
                per_case[label] = old
                continue
        ds = run_case(scenario, space, configs, budget=budgets[-1], seeds=seeds, progress=progress)
        ds.attrs["part_key"] = key
        if part is not None:
            write_netcdf(ds, part)
        per_case[label] = ds
    wall = time.perf_counter() - t0
    runs = xr.concat(
        list(per_case.values()),
        dim="case",
        join="outer",
        combine_attrs="override",
        coords="minimal",
        compat="override",
    )
    runs = runs.assign_coords(
        case=(
            "case",
            np.array(list(per_case), dtype=object),
            {"units": "1", "long_name": "parameter space"},
        )
    )
    runs["description"] = runs["description"].isel(case=0, drop=True)
    runs["corner_starts"] = runs["corner_starts"].isel(case=0, drop=True)
    table = summarize(runs, budgets, tol)
    out = xr.merge([runs, table], combine_attrs="override")
    out["n_free"] = (
        "case",
        [cases[c].dim for c in per_case],
        {"units": "1", "long_name": "free parameters"},
    )
    out.attrs = provenance(
        scenario,
        study="worst-case search benchmark (optimisers side by side)",
        seeds=",".join(str(s) for s in seeds),
        budgets=",".join(str(b) for b in budgets),
        optimizers=",".join(labels),
        tol=float(tol),
        wall_s=round(wall, 1),
        spaces="; ".join(f"{k}: {s.free_names} fixed {s.fixed_values}" for k, s in cases.items()),
    )
    return out


#: the variables :func:`summarize` adds (dropped before benchmarks are combined)
_SUMMARY = (
    "psi_star",
    "x_star",
    "star_found_by",
    "psi_median",
    "psi_q25",
    "psi_q75",
    "psi_min",
    "frac_within",
    "sims_to_reach_median",
    "wall_to_reach_median",
    "n_seeds",
    "tol",
)


def combine(datasets: Sequence[xr.Dataset], tol: float | None = None) -> xr.Dataset:
    """Benchmarks of other optimisers on the same cases, seeds and budget as one, with
    the table recomputed (ψ* over every run of all of them).

    Raises
    ------
    ValueError
        When the cases, seeds or run budgets differ, or an optimiser appears twice.
    """
    if not datasets:
        raise ValueError("no benchmark to combine")
    first = datasets[0]
    for ds in datasets[1:]:
        for dim in ("case", "seed", "simulation"):
            if not np.array_equal(ds[dim].values, first[dim].values):
                raise ValueError(f"benchmarks differ in {dim}; expected the same {dim} values")
    labels = [str(o) for ds in datasets for o in ds["optimizer"].values]
    if len(set(labels)) != len(labels):
        raise ValueError(f"optimisers {labels} appear more than once")
    runs = [ds.drop_vars([v for v in _SUMMARY if v in ds]).drop_dims("budget") for ds in datasets]
    out = xr.concat(
        runs,
        dim="optimizer",
        data_vars="minimal",
        coords="minimal",
        compat="override",
        combine_attrs="override",
    )
    tol = float(first["tol"]) if tol is None else float(tol)
    budgets = [int(b) for b in first["budget"].values]
    out = xr.merge([out, summarize(out, budgets, tol)], combine_attrs="override")
    out.attrs = dict(first.attrs)
    out.attrs["optimizers"] = ",".join(labels)
    out.attrs["wall_s"] = round(sum(float(ds.attrs.get("wall_s", 0.0)) for ds in datasets), 1)
    out.attrs["combined_from"] = "; ".join(str(ds.attrs.get("created", "?")) for ds in datasets)
    return out


def table_frame(ds: xr.Dataset):
    """The benchmark table as a DataFrame: one row per case, optimiser and budget."""
    cols = [
        "psi_median",
        "psi_q25",
        "psi_q75",
        "psi_min",
        "frac_within",
        "sims_to_reach_median",
        "wall_to_reach_median",
    ]
    df = ds[cols].to_dataframe()[cols]
    return df


def print_table(ds):
    import pandas as pd

    with pd.option_context("display.width", 160, "display.max_rows", 500):
        print(table_frame(ds).round(3))
    for c in ds["case"].values:
        print(
            f"{c}: best-known worst case {float(ds.psi_star.sel(case=c)):.4f} deg "
            f"({ds.star_found_by.sel(case=c).item()}) at",
            dict(zip(ds.parameter.values, np.round(ds.x_star.sel(case=c).values, 4), strict=True)),
        )
