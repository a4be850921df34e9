"""The worst-case search interface (aocs_lib.methods.search), its benchmark and the study:
every adapter against analytic maxima in a box with mixed units, the exact budget, the
history, seeds, bad input, and the statement a user can sign."""

import json
import warnings

import numpy as np
import pytest
import xarray as xr
from conftest import KERNEL_RTOL

import aocs_lib
from aocs_lib.__main__ import main as cli
from aocs_lib.io import open_netcdf
from aocs_lib.methods import search
from aocs_lib.papers import p1
from aocs_lib.profiles import WorstCaseSizes
from aocs_lib.report import figures_studies
from aocs_lib.space import ParameterSpace
from aocs_lib.studies import search_benchmark as bench
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.worst_case import bound_location, statement, worst_case

#: a box with P1's units: relative inertia errors, angles [deg], density factor
BOX = [(-0.05, 0.05), (-5.0, 5.0), (0.75, 1.25)]
LO, HI = np.array(BOX).T


def _u(x):
    return (np.asarray(x) - LO) / (HI - LO)


def bowl(x):
    """Smooth, maximum 10 at an interior point u = (0.3, 0.7, 0.55)."""
    u = _u(x)
    return 10.0 - np.sum((u - [0.3, 0.7, 0.55]) ** 2, axis=1)


def edge(x):
    """Main effects and a two-factor interaction with a maximum on an edge of the box,
    the shape of ψ near P1's worst case: 13 at u = (1, 1, 0.3)."""
    u = _u(x)
    return 10.0 + u[:, 0] + u[:, 1] + u[:, 0] * u[:, 1] - 4.0 * (u[:, 2] - 0.3) ** 2


def bumps(x):
    """Two bumps: the higher (1.0) at u = (0.8, 0.2, 0.8), a wider lower one (0.7) at
    u = (0.2, 0.7, 0.3) that a greedy search falls into."""
    u = _u(x)
    a = np.exp(-np.sum((u - [0.8, 0.2, 0.8]) ** 2, axis=1) / 0.05)
    b = 0.7 * np.exp(-np.sum((u - [0.2, 0.7, 0.3]) ** 2, axis=1) / 0.15)
    return a + b


def _bumps_max():
    """The higher bump's peak, a little above 1 (the lower bump's tail adds to it): by
    Nelder-Mead from the peak of the higher bump alone."""
    from scipy.optimize import minimize

    u0 = np.array([0.8, 0.2, 0.8])
    r = minimize(
        lambda u: -bumps((LO + u * (HI - LO))[None])[0],
        u0,
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": 1e-14},
    )
    return -float(r.fun)


FUNCTIONS = {"bowl": (bowl, 10.0), "edge": (edge, 13.0), "bumps": (bumps, _bumps_max())}

#: relative tolerance on the maximum each adapter must reach within BUDGET: the
#: optimisers converge (1e-3); the baselines only sample, and 5 % still tells the higher
#: bump (1.0) from the lower (0.7); scipy's DE re-draws a trial component that leaves
#: the box at random, so a maximum on a bound (``edge``) is approached slowly: 0.5 %
BUDGET = 2000
TOLERANCE = {"random": 0.05, "sobol": 0.05, "de": 5e-3}
DEFAULT_TOLERANCE = 1e-3
#: cmaes_edges and cmaes_lines search the boundary first (corners, edges, a local CMA-ES
#: run); the narrow interior bump is found by their global restarts, the first of which
#: comes after about 1 000 simulations here (and for some seeds not within 6 000:
#: docs/worst_case.md)
BUDGETS = {("cmaes_edges", "bumps"): 4000, ("cmaes_lines", "bumps"): 4000}


@pytest.mark.parametrize("fname", list(FUNCTIONS))
@pytest.mark.parametrize("method", list(search.OPTIMIZERS))
def test_each_adapter_finds_the_analytic_maximum_within_budget(method, fname):
    fun, fmax = FUNCTIONS[fname]
    budget = BUDGETS.get((method, fname), BUDGET)
    r = search.search(fun, BOX, method=method, budget=budget, seed=3)
    tol = TOLERANCE.get(method, DEFAULT_TOLERANCE)
    assert r.fun >= fmax * (1 - tol) - 1e-12, f"{method} on {fname}: {r.fun} < {fmax}"
    assert r.fun <= fmax + 1e-12
    assert r.n_simulations <= budget
    assert np.all((r.x >= LO) & (r.x <= HI))


@pytest.mark.parametrize("method", list(search.OPTIMIZERS))
def test_budget_is_exact_and_history_has_one_row_per_simulation(method):
    seen = []

    def fun(x):
        seen.append(x.copy())
        return edge(x)

    budget = 157  # not a multiple of any population
    r = search.search(
        fun,
        BOX,
        method=method,
        budget=budget,
        seed=1,
        names=["a", "b", "c"],
        units=["1", "deg", "1"],
    )
    rows = np.concatenate(seen)
    assert rows.shape[0] == r.n_simulations == budget and r.stop_reason == "budget"
    h = r.history
    assert h.sizes["simulation"] == budget
    np.testing.assert_array_equal(np.stack([h[k].values for k in "abc"], 1), rows)
    np.testing.assert_array_equal(h["psi"].values, edge(rows))
    np.testing.assert_array_equal(h["best_so_far"].values, np.maximum.accumulate(edge(rows)))
    assert h["b"].attrs["units"] == "deg" and h["psi"].attrs["units"] == "deg"
    assert np.all(np.diff(h["batch"].values) >= 0) and np.all(np.diff(h["wall_s"].values) >= 0)
    batched = search.OPTIMIZERS[method].batched
    assert (h["batch"].values.max() + 1 < budget) == batched  # populations in one call
    assert r.fun == h["psi"].max() and np.array_equal(r.x, rows[int(np.argmax(h["psi"].values))])
    for var in h.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs, var.name


@pytest.mark.parametrize("method", list(search.OPTIMIZERS))
def test_seeds_reproduce_bit_for_bit(method):
    a = search.search(bumps, BOX, method=method, budget=200, seed=7).history
    b = search.search(bumps, BOX, method=method, budget=200, seed=7).history
    xr.testing.assert_identical(a.drop_vars("wall_s"), b.drop_vars("wall_s"))
    c = search.search(bumps, BOX, method=method, budget=200, seed=8).history
    same = np.array_equal(a["psi"].values, c["psi"].values)
    assert same == search.OPTIMIZERS[method].deterministic


def test_lockstep_gives_every_search_its_own_history_row_for_row():
    """run_together: one objective call per round for the populations of every running
    search, and each search's history that of search() alone (wall time aside)."""
    specs = [(m, seed) for m in search.OPTIMIZERS for seed in (0, 5)]
    alone = [search.search(bumps, BOX, method=m, budget=157, seed=s) for m, s in specs]
    calls = []

    def fun(x):
        calls.append(x.shape[0])
        return bumps(x)

    asks = [search.AskTell(BOX, method=m, budget=157, seed=s) for m, s in specs]
    together = search.run_together(fun, asks)
    for (m, s), a, b in zip(specs, alone, together, strict=True):
        xr.testing.assert_identical(a.history.drop_vars("wall_s"), b.history.drop_vars("wall_s"))
        assert np.all(np.diff(b.history["wall_s"].values) >= 0), (m, s)
    rounds = max(int(r.history["batch"].max()) + 1 for r in alone)
    assert len(calls) == rounds and sum(calls) == sum(r.n_simulations for r in alone)
    # chunks split a round without changing a row
    again = search.run_together(
        bumps, [search.AskTell(BOX, method="cmaes_lines", budget=157, seed=5)], chunk=7
    )[0]
    xr.testing.assert_identical(
        again.history.drop_vars("wall_s"),
        alone[specs.index(("cmaes_lines", 5))].history.drop_vars("wall_s"),
    )


def test_ask_tell_protocol_and_its_errors():
    s = search.AskTell(BOX, method="random", budget=100, seed=1)
    with pytest.raises(RuntimeError, match="without a pending ask"):
        s.tell(np.zeros(50))
    x = s.ask()
    assert x.shape == (50, 3) and np.array_equal(s.ask(), x)  # asked again: the same rows
    s.tell(edge(x))
    s.tell(edge(s.ask()))
    assert s.ask() is None and s.result.n_simulations == 100
    assert s.result.fun == pytest.approx(float(np.max(s.result.history["psi"])))
    with pytest.raises(ValueError, match="unknown optimiser"):  # checked before it runs
        search.AskTell(BOX, method="cma")
    bad = search.AskTell(BOX, method="random", budget=100)
    bad.ask()
    bad.tell(np.zeros(3))  # the wrong shape: raised at the next ask
    with pytest.raises(ValueError, match="fun returned an array of shape"):
        bad.ask()
    stopped = search.AskTell(BOX, method="dual_annealing", budget=500)
    stopped.ask()
    stopped.close()  # its thread unwinds
    assert not stopped._thread.is_alive() and stopped.result is None


def needle(x):
    """7 parameters (the box of BOX, repeated): main effects and interactions whose 4th
    best corner has, along one edge, a ramp rising to a narrow peak (width 2 % of the
    range) before a cliff -- the shape of psi beyond P1 along dphi3 (docs/worst_case.md)."""
    lo = np.resize(LO, 7)
    hi = np.resize(HI, 7)
    u = (np.asarray(x) - lo) / (hi - lo)
    c = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # the corner of the peak
    base = 10.0 + u @ np.array([-1.0, 1.0, -1.0, -1.0, 0.3, 0.2, -0.45])
    off = np.delete(u - c, 5, axis=1)
    along = u[:, 5]
    ramp = np.where(along < 0.56, 3.0 * along, 3.0 * 0.56 - 40.0 * (along - 0.56))
    peak = 6.0 * np.exp(-0.5 * ((along - 0.56) / 0.02) ** 2)
    return base + (ramp + peak) * np.exp(-0.5 * np.sum((off / 0.15) ** 2, axis=1))


def test_cmaes_lines_finds_a_narrow_peak_on_an_edge_of_the_4th_best_corner_in_300():
    box = [BOX[k % 3] for k in range(7)]
    lo, hi = np.array(box).T
    peak = lo + np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.56, 0.0]) * (hi - lo)
    fmax = float(needle(peak[None])[0])
    corners = needle(lo + search.corner_points(7) * (hi - lo))
    at_c = float(needle(np.where(np.arange(7) == 1, hi, lo)[None])[0])
    assert np.sort(corners)[-4] == at_c  # the peak's corner is the 4th best
    assert corners.max() < 0.9 * fmax
    found = [
        search.search(needle, box, method="cmaes_lines", budget=300, seed=s).fun
        for s in range(20)
    ]
    assert sum(f >= 0.99 * fmax for f in found) >= 19, found


def test_corner_start_visits_every_corner_first():
    r = search.search(edge, BOX, method="cmaes_corners", budget=100, seed=0)
    h = r.history.isel(simulation=slice(0, 8))
    assert set(h["stage"].values) == {"corners"}
    corners = np.stack([h[k].values for k in ("x0", "x1", "x2")], 1)
    np.testing.assert_array_equal(corners, LO + search.corner_points(3) * (HI - LO))
    assert search.OPTIMIZERS["cmaes_corners"].corner_starts
    assert not search.OPTIMIZERS["cmaes"].corner_starts


def test_polish_spends_its_share_and_refines_an_interior_maximum():
    plain = search.search(bowl, BOX, method="random", budget=200, seed=2)
    polished = search.search(bowl, BOX, method="random", budget=200, seed=2, polish=0.5)
    stages = polished.history["stage"].values
    assert (stages == "polish").sum() == 100 and polished.n_simulations == 200
    assert polished.fun > plain.fun and polished.fun > 10.0 - 1e-6


def test_diverged_runs_are_kept_and_never_the_worst_case():
    def fun(x):
        v = edge(x)
        return np.where(_u(x)[:, 0] > 0.9, np.nan, v)  # the true maximum diverges

    r = search.search(fun, BOX, method="cmaes", budget=300, seed=0)
    assert r.n_nonfinite > 0 and np.isnan(r.history["psi"].values).sum() == r.n_nonfinite
    assert np.isfinite(r.fun) and _u(r.x)[0] <= 0.9
    best = r.history["best_so_far"].values
    first = int(np.flatnonzero(np.isfinite(r.history["psi"].values))[0])
    assert np.isnan(best[:first]).all() and np.isfinite(best[first:]).all()


def test_bad_input_names_what_is_allowed():
    with pytest.raises(ValueError, match=r"unknown optimiser 'cma'; expected one of \("):
        search.search(edge, BOX, method="cma")
    with pytest.raises(ValueError, match=r"smaller than one population of 'cmaes_corners'.*128"):
        search.search(edge, [(0.0, 1.0)] * 7, method="cmaes_corners", budget=100)
    with pytest.raises(ValueError, match=r"smaller than one population of 'random'"):
        search.search(edge, BOX, method="random", budget=10)
    with pytest.raises(ValueError, match=r"b bounds \(-6, 5\) lie outside its allowed range"):
        search.search(
            edge, [(-0.05, 0.05), (-6, 5), (0.75, 1.25)], names="abc", limits={"b": (-5, 5)}
        )
    with pytest.raises(ValueError, match=r"x0 bounds \(0.05, -0.05\) are reversed"):
        search.search(edge, [(0.05, -0.05), (-5, 5), (0.75, 1.25)])
    with pytest.raises(ValueError, match=r"budget = 0"):
        search.search(edge, BOX, budget=0)
    with pytest.raises(ValueError, match=r"seed = -1"):
        search.search(edge, BOX, seed=-1)
    with pytest.raises(ValueError, match=r"polish = 1"):
        search.search(edge, BOX, polish=1.0)
    with pytest.raises(ValueError, match="fun returned an array of shape"):
        search.search(lambda x: np.zeros(1), BOX, method="random", budget=100)


# ------------------------------------------------------------------------------ study
def test_bound_location_names_corner_edge_face_and_interior():
    b = [(0.0, 1.0)] * 3
    names = ["a", "b", "c"]
    cases = {
        "corner": [0.0, 1.0, 0.995],
        "edge": [0.0, 1.0, 0.5],
        "face": [0.0, 0.4, 0.5],
        "interior": [0.2, 0.4, 0.5],
    }
    for where, x in cases.items():
        ds = bound_location(x, b, names)
        assert str(ds["location"].values) == where
    assert list(bound_location(cases["edge"], b, names)["at_bound"].values) == [-1, 1, 0]
    with pytest.raises(ValueError, match="bound_tol"):
        bound_location(cases["edge"], b, names, bound_tol=0.6)


def test_search_worst_case_keeps_the_variables_p1s_tables_read(tiny):
    space = p1.cases()["six_params"]
    ds = worst_case(tiny, space, method="cmaes_corners", budget=100, seed=1, progress=False)
    assert int(ds["n_evaluations"]) == 100 and ds.sizes["simulation"] == 100
    assert float(ds["psi_worst"]) == float(np.nanmax(ds["psi"].values))
    assert float(ds["worst_psi"]) == float(ds["psi_worst"])
    assert float(ds["worst_drho"]) == 1.25 and int(ds["n_particles"]) == 64
    np.testing.assert_array_equal(
        ds["x_worst"].values, ds["position"].values[int(np.nanargmax(ds["psi"].values))]
    )
    t = p1.add_tables(ds, "worst_case", "six_params")
    assert "table5_ours" in t and "table6_ours" in t
    for var in ds.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs, var.name
    again = worst_case(tiny, space, method="cmaes_corners", budget=100, seed=1, progress=False)
    np.testing.assert_array_equal(ds["psi"].values, again["psi"].values)


def test_each_worst_case_method_name_is_one_algorithm_with_one_schema(tiny):
    from aocs_lib.studies.worst_case import METHODS, RESTARTED_SWARM, VARIABLES

    assert len(set(METHODS)) == len(METHODS) and RESTARTED_SWARM not in search.OPTIMIZERS
    space = p1.cases()["six_params"]
    swarm = worst_case(tiny, space, sizes=WorstCaseSizes({6: 4}, 1, 2), seed=1, progress=False)
    budgeted = worst_case(tiny, space, method="pso", budget=40, seed=1, progress=False)
    for ds, method in ((swarm, RESTARTED_SWARM), (budgeted, "pso")):  # two swarms, two names
        assert set(VARIABLES) <= set(ds.data_vars), set(VARIABLES) - set(ds.data_vars)
        assert str(ds["method"].values) == method
    assert int(swarm["n_simulations"]) == int(swarm["restart_n_evaluations"].sum())
    assert int(budgeted["n_simulations"]) == int(budgeted["n_evaluations"]) <= 40
    assert statement(swarm)["n_simulations"] == int(swarm["n_simulations"])


def test_worst_case_method_choice_and_its_errors(tiny):
    space = p1.cases()["six_params"]
    ds = worst_case(tiny, space, budget=64, seed=1, progress=False)  # the default method
    from aocs_lib.studies.worst_case import DEFAULT_METHOD

    assert str(ds["method"].values) == DEFAULT_METHOD
    with pytest.raises(ValueError, match=r"method = 'nope'; expected one of \('pso_restarts', "):
        worst_case(tiny, space, method="nope", progress=False)
    quick = worst_case(tiny, space, method="random", profile="quick", seed=1, progress=False)
    assert int(quick["n_evaluations"]) == aocs_lib.profile("quick").worst_case.budget
    swarm = worst_case(tiny, space, sizes=WorstCaseSizes({6: 4}, 1, 1), seed=1, progress=False)
    assert "restart" in swarm.dims and int(swarm["n_particles"]) == 4  # the sizes say pso
    with pytest.raises(ValueError, match="method = 'pso_restarts' takes its sizes"):
        worst_case(tiny, space, method="pso_restarts", budget=300, progress=False)
    wide = ParameterSpace.default(dphi1_deg=(-10.0, 10.0))
    with pytest.raises(
        ValueError,
        match=r"dphi1_deg bounds \(-10, 10\) lie outside its "
        r"allowed range \[-5, 5\]",
    ):
        worst_case(tiny, wide, method="cmaes", progress=False)


def test_statement_puts_the_worst_case_beside_corners_and_ensemble(tiny):
    space = p1.cases()["six_params"]
    ds = worst_case(tiny, space, method="cmaes_corners", budget=120, seed=1, progress=False)
    corners = corner_sweep(tiny, space)
    ens = xr.Dataset({"psi_max": 0.2, "n_members": 26492})
    s = statement(ds, corners=corners, ensemble=ens)
    assert s["psi_worst"] == float(ds["psi_worst"])
    assert s["corner_max"] == pytest.approx(float(corners["psi"].max()))
    assert s["corner_margin"] >= 0 and s["consistent"]  # the corners come first
    assert s["wilks_quantile"] == pytest.approx(0.01 ** (1 / 26492))
    assert s["dkw_epsilon"] == pytest.approx(0.01, rel=1e-3)  # P1's n for eps = p = 0.01
    assert set(s["at_lower"]) | set(s["at_upper"]) | set(s["inside"]) == set(space.free_names)
    assert s["location"] in s["text"] and "26492" in s["text"] and "Wilks" in s["text"]
    low = statement(ds, ensemble=xr.Dataset({"psi_max": 1e3, "n_members": 10}))
    assert not low["consistent"] and "BELOW" in low["text"]


# -------------------------------------------------------------------------- benchmark
def _fake_runs(curves, psi_star_run=(0, 0)):
    """A run_case-like Dataset from best-so-far curves (optimizer, seed, simulation)."""
    curves = np.asarray(curves, dtype=float)
    n_o, n_s, n = curves.shape
    x = np.zeros((n_o, n_s, 1))
    return xr.Dataset(
        {
            "best_so_far": (("optimizer", "seed", "simulation"), curves),
            "wall_s": (
                ("optimizer", "seed", "simulation"),
                np.broadcast_to(np.arange(1, n + 1) * 0.5, curves.shape).copy(),
            ),
            "psi_best": (("optimizer", "seed"), curves[..., -1]),
            "x_best": (("optimizer", "seed", "parameter"), x),
        },
        coords={
            "optimizer": ["a", "b"][:n_o],
            "seed": np.arange(n_s),
            "simulation": np.arange(1, n + 1),
            "parameter": ["p"],
        },
    )


def test_summary_counts_seeds_within_one_percent_and_simulations_to_reach_it():
    # psi* = 10; seed curves of optimizer a reach 9.9 at simulation 2 and 4, b never
    a = [[5, 9.9, 9.9, 10.0], [5, 6, 7, 9.95]]
    b = [[1, 2, 3, 4], [1, 2, 3, 9.8]]
    t = bench.summarize(_fake_runs([a, b]), budgets=[2, 4], tol=0.01)
    assert float(t["psi_star"]) == 10.0
    np.testing.assert_array_equal(t["frac_within"].sel(optimizer="a").values, [0.5, 1.0])
    np.testing.assert_array_equal(t["frac_within"].sel(optimizer="b").values, [0.0, 0.0])
    np.testing.assert_array_equal(t["sims_to_reach_median"].sel(optimizer="a").values, [2, 3])
    np.testing.assert_array_equal(t["wall_to_reach_median"].sel(optimizer="a").values, [1.0, 1.5])
    assert np.isnan(t["sims_to_reach_median"].sel(optimizer="b").values).all()
    np.testing.assert_array_equal(t["psi_median"].sel(optimizer="a").values, [7.95, 9.975])
    with pytest.raises(ValueError, match=r"budgets \[5\] outside the runs' 1..4"):
        bench.summarize(_fake_runs([a, b]), budgets=[5])


def test_benchmark_runs_end_to_end_with_units_and_rejects_unknown_optimisers(tiny, tmp_path):
    cases = {"six_params": p1.cases()["six_params"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = bench.run_benchmark(
            tiny,
            cases,
            budgets=[64, 100],
            seeds=2,
            optimizers=["random", "cmaes_corners", "direct"],
            parts_dir=tmp_path / "parts",
            progress=False,
        )
    assert ds.sizes["seed"] == 2 and ds.sizes["simulation"] == 100
    assert float(ds["psi_star"].sel(case="six_params")) == float(ds["psi_best"].max())
    np.testing.assert_array_equal(
        ds["best_so_far"].sel(optimizer="direct", seed=0),
        ds["best_so_far"].sel(optimizer="direct", seed=1),
    )
    for var in ds.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs, var.name
    assert "git_revision" in ds.attrs and (tmp_path / "parts" / "six_params.nc").exists()
    fig = figures_studies.search_benchmark(ds, highlight="cmaes_corners", budget=64)
    titles = [ax.get_title() for ax in fig.axes]  # readable: the count, not the case key
    assert titles[0].startswith("6 free parameters: median") and "six_params" not in str(titles)
    with pytest.raises(ValueError, match=r"unknown optimiser\(s\) \['cma'\]"):
        bench.run_benchmark(tiny, cases, budgets=[100], seeds=1, optimizers=["cma"])
    with pytest.raises(ValueError, match="smaller than one population of 'cmaes_corners'"):
        bench.run_benchmark(
            tiny,
            {"all": ParameterSpace.default()},
            budgets=[100],
            seeds=1,
            optimizers=["cmaes_corners"],
        )


def test_benchmark_in_lockstep_equals_one_search_after_another_on_p1s_scenario(tiny):
    """The lockstep benchmark (every run's populations in one simulate call a round,
    split into chunks) gives every run the history it has alone, to the kernel's
    rounding; seeds reproduce."""
    cases = p1.cases()
    configs = {
        k: c
        for k, c in bench.configurations().items()
        if k in ("random", "pso", "cmaes_lines", "de", "direct", "dual_annealing")
    }
    kw = {"budget": 100, "seeds": [0, 3], "progress": False}
    alone = bench.run_case(tiny, cases["six_params"], configs, lockstep=False, **kw)
    together = bench.run_case(tiny, cases["six_params"], configs, chunk=50, **kw)
    for var in ("best_so_far", "psi_best", "x_best"):
        np.testing.assert_allclose(together[var], alone[var], rtol=KERNEL_RTOL, err_msg=var)
    np.testing.assert_array_equal(together["n_simulations"], alone["n_simulations"])
    assert (together["psi_best"].sel(seed=0) != together["psi_best"].sel(seed=3)).any()


def test_combined_benchmarks_recompute_the_best_known_worst_case_over_all_runs():
    a = [[5, 9.9, 9.9, 10.0], [5, 6, 7, 9.95]]
    b = [[1, 2, 3, 4], [1, 2, 3, 9.8]]
    one = _fake_runs([a, b]).expand_dims(case=["c"])
    two = _fake_runs([[[1, 1, 1, 20.0], [1, 1, 1, 1]]]).expand_dims(case=["c"])
    two = two.assign_coords(optimizer=["z"])
    parts = [xr.merge([d, bench.summarize(d, [2, 4])]) for d in (one, two)]
    both = bench.combine(parts)
    assert list(both["optimizer"].values) == ["a", "b", "z"]
    assert float(both["psi_star"].sel(case="c")) == 20.0  # the new optimiser's run
    assert float(both["frac_within"].sel(case="c", optimizer="a", budget=4)) == 0.0
    with pytest.raises(ValueError, match="appear more than once"):
        bench.combine([parts[0], parts[0]])


def test_benchmark_command_runs_p1s_scenario_at_its_converged_step(tmp_path, capsys):
    args = ["--duration-orbits", "1.1", "--budgets", "50", "--seeds", "1", "--optimizers",
            "random", "--cases", "six_params", "--no-progress"]
    assert cli(["search-benchmark", *args, "--out", str(tmp_path / "a.nc")]) == 0
    step = json.loads(open_netcdf(tmp_path / "a.nc").attrs["scenario"])["step_s"]
    scn = aocs_lib.load_scenario(p1.SCENARIO)
    assert step == scn.step_s == scn.disturbance_hold_s  # the file's step is the converged one
    assert f"RK4 step {scn.step_s:g} s" in capsys.readouterr().out
