"""Worst case: the point of the box with the largest ψ, by P1's restarted particle swarm
(P1 §6) or any optimiser of :mod:`aocs_lib.methods.search` under a budget of
simulations, and the statement a user can sign about it (:func:`statement`).

Every method returns one schema (:data:`VARIABLES`) plus its own history: the kept
swarm's iterations for :data:`RESTARTED_SWARM`, every simulation for a search."""

from __future__ import annotations

import numpy as np
import xarray as xr

from aocs_lib.methods import pso, search, statistics
from aocs_lib.methods.sampling import dkw_epsilon
from aocs_lib.profiles import PROFILES, RESTARTED_SWARM, WorstCaseSizes
from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate, simulate_psi
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import (
    STEP_ATTRS,
    psi_or_nan,
    space_attrs,
    step_check,
    study_provenance,
)

__all__ = [
    "DEFAULT_BUDGET",
    "DEFAULT_METHOD",
    "METHODS",
    "RESTARTED_SWARM",
    "VARIABLES",
    "bound_location",
    "statement",
    "swarm_history",
    "worst_case",
]

#: the default optimiser and its budget [simulations]: the full-size profile's, the one
#: the search benchmark supports (docs/worst_case.md: ``cmaes_lines``, on P1's scenario
#: within 1 % of the best-known worst case for 20 of 20 seeds within 300 simulations in
#: both runs with 6 and with 7 free parameters)
DEFAULT_METHOD = PROFILES["paper"].worst_case.method
DEFAULT_BUDGET = PROFILES["paper"].worst_case.budget
#: every method :func:`worst_case` accepts, each name one algorithm: P1 §6's swarm as
#: the study runs it (:data:`~aocs_lib.profiles.RESTARTED_SWARM`: ``restarts`` swarms of
#: the sizes' particles and iterations, seeds ``seed + r``, the best kept) and the search
#: registry's optimisers (whose ``"pso"`` is another algorithm: swarms restarted until
#: a budget of simulations is spent)
METHODS = (RESTARTED_SWARM, *search.OPTIMIZERS)
#: the variables every method's Dataset holds (its history comes beside them), besides
#: the ``worst_*`` of :func:`~aocs_lib.methods.statistics.worst_member`, where the point
#: lies (:func:`bound_location`) and the step check
VARIABLES = (
    "psi_worst",
    "x_worst",
    "parameter_units",
    "method",
    "budget",
    "n_simulations",
    "n_particles",
    "max_iter",
    "n_iterations",
    "n_evaluations",
    "n_nonfinite",
    "stop_reason",
)
#: a parameter within this fraction of its range of a bound counts as at that bound
BOUND_TOL = 0.01
#: points whose ψ is rerun at finer steps: the worst found and the next best ones
CHECKED_POINTS = 3

_HISTORY_UNITS = {
    "position": "per parameter (see parameter_units)",
    "value": "deg",
    "best_value": "deg",
    "best_position": "per parameter (see parameter_units)",
    "c_in": "1",
    "c_cog": "1",
    "c_soc": "1",
    "lower": "per parameter",
    "upper": "per parameter",
}


def swarm_history(res: pso.PSOResult) -> tuple[xr.Dataset, dict]:
    """A swarm's history with units and coordinate descriptions, and its attrs."""
    hist = res.history.copy()
    attrs = dict(hist.attrs)
    hist.attrs = {}
    for k, u in _HISTORY_UNITS.items():
        hist[k].attrs["units"] = u
    hist["parameter"] = hist["parameter"].astype(object)
    for c, ln in (("iteration", "PSO iteration (0 = initial swarm)"), ("particle", "particle")):
        hist[c].attrs.update(units="1", long_name=ln)
    hist["parameter"].attrs.update(units="1", long_name="parameter name")
    return hist, attrs


def _with_worst_point(out: xr.Dataset, res, space, free) -> xr.Dataset:
    """``psi_worst``, ``x_worst`` and ``parameter_units`` of a search result ``res``."""
    out["psi_worst"] = ((), float(res.fun), {"units": "deg", "long_name": "worst psi found"})
    out["x_worst"] = (
        "parameter",
        np.asarray(res.x, dtype=float),
        {"units": "see parameter_units", "long_name": "parameters of the worst psi"},
    )
    out["parameter_units"] = (
        "parameter",
        np.array([space.units_of(k) for k in free], dtype=object),
        {"units": "1", "long_name": "unit of each parameter"},
    )
    return out


def _with_step_check(out, scenario, space, points, what) -> tuple[xr.Dataset, dict]:
    """The step error of the worst point found and the next best ``points`` (rows)."""
    pts = np.asarray(points, dtype=float).reshape(-1, len(space.free_names))[:CHECKED_POINTS]
    chk = step_check(scenario, space.frame(pts).reset_index(drop=True), what=what)
    out = xr.merge([out, chk], combine_attrs="override")
    out["worst_psi_step_error_deg"] = (
        (),
        float(chk["psi_step_error_deg"].values[0]),
        {"units": "deg", "long_name": "estimated RK4 step error of the worst psi found"},
    )
    attrs = {k: chk.attrs[k] for k in STEP_ATTRS}
    attrs["step_s"] = float(scenario.step_s)
    return out, attrs


def worst_case(
    scenario: Scenario,
    space: ParameterSpace | None = None,
    *,
    method: str | None = None,
    budget: int | None = None,
    options: dict | None = None,
    profile=None,
    sizes: WorstCaseSizes | None = None,
    seed: int = 2025,
    swarm: pso.SwarmOptions | None = None,
    bound_tol: float = BOUND_TOL,
    progress: bool = True,
) -> xr.Dataset:
    """Worst ψ over ``space``: P1's restarted particle swarm, or an optimiser of
    :mod:`aocs_lib.methods.search` under a budget of simulations.

    The objective is ψ of the batched simulator: every population is simulated in one
    :func:`~aocs_lib.sim.simulate.simulate` call. A diverged run gives NaN, which no
    optimiser prefers, counted in ``n_nonfinite``.

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace, optional
        Search box (its free parameters); default :meth:`ParameterSpace.default`. Every
        bound must lie inside the scenario's own box (:attr:`Scenario.space`: the
        parameter registry's, with the scenario's ``[uncertainty]``).
    method : str, optional
        One of :data:`METHODS`: :data:`RESTARTED_SWARM` (P1 §6: swarms of the
        profile's sizes, restarted) or a key of :data:`aocs_lib.methods.search.OPTIMIZERS`.
        Default: the method of ``sizes``/``profile`` when given, else
        :data:`DEFAULT_METHOD`, the optimiser the search benchmark supports
        (``docs/worst_case.md``).
    budget : int, optional
        Simulations for a search method (default: ``sizes``/``profile``'s budget, else
        :data:`DEFAULT_BUDGET`); the swarm's size comes from ``profile``/``sizes``.
    options : dict, optional
        Settings of the search optimiser (:func:`aocs_lib.methods.search.search`).
    profile : str or Profile, optional
        Its ``worst_case`` sizes: the method, the swarm (particles for the box's
        dimension, iterations, restarts) or the budget; ``sizes`` overrides them. The
        swarm's sizes default to the ``"paper"`` profile's.
    seed : int
        Seed of the search; for the swarm, of the first swarm (restart ``r`` uses
        ``seed + r``).
    swarm : pso.SwarmOptions, optional
        The restarted swarm's stopping rule and coefficients (default
        :class:`~aocs_lib.methods.pso.SwarmOptions()`); a search method ignores it.
    bound_tol : float
        A parameter within this fraction of its range of a bound counts as at that
        bound (``at_bound``, ``location``).

    Returns
    -------
    Dataset
        Every method, :data:`VARIABLES`: ``psi_worst`` [deg], ``x_worst`` (parameter),
        ``parameter_units``, ``method``, ``budget`` (the swarm: the most simulations
        its sizes allow), ``n_simulations`` (all the method ran), ``n_particles``,
        ``max_iter``, ``n_iterations``, ``n_evaluations``, ``n_nonfinite``,
        ``stop_reason``; the ``worst_*`` variables of
        :func:`aocs_lib.methods.statistics.worst_member` at the worst point (its δJ and
        J̃), and where it lies (:func:`bound_location`: ``at_bound``, ``location``,
        ``n_at_bound``). Its history: :data:`RESTARTED_SWARM`, the kept swarm's
        (``position`` (iteration, particle, parameter), ``value``, ``best_value``
        [deg], coefficients) and ``restart_*`` over ``restart`` (every swarm's best ψ,
        iterations, evaluations), ``best_restart``; ``n_evaluations`` is the kept
        swarm's ``n_particles * (nit + 1)``, initial swarm included. A search method:
        every simulation over ``simulation`` (parameters, ``psi``, ``best_so_far``,
        ``batch``, ``stage``, ``wall_s``); ``n_particles`` is the method's first
        population, ``n_iterations`` its objective calls minus one and
        ``n_evaluations`` its simulations.

    Raises
    ------
    ValueError
        An unknown method (naming the allowed ones), ``budget`` or ``options`` with
        the restarted swarm, a budget smaller than one population, bounds outside the
        scenario's box, ``restarts < 1``.

    Notes
    -----
    Restarts: a single swarm can stop early on a local maximum of the rugged ψ
    landscape; independent swarms are the cheap cure, the best is kept. A search is
    a lower bound of the true worst case; :func:`statement` puts it beside the corners
    and the ensemble maximum.
    """
    space = ParameterSpace.default() if space is None else space
    scenario = resolve_step(scenario)
    if sizes is None and profile is not None:
        sizes = get_profile(profile).worst_case
    if method is None:
        method = DEFAULT_METHOD if sizes is None else sizes.method
    if method not in METHODS:
        raise ValueError(f"method = {method!r}; expected one of {METHODS}")
    free = space.free_names
    limits = {k: scenario.space.bounds_of(k) for k in free if k in scenario.space.names}
    search.check_box([space.bounds_of(k) for k in free], free, limits)
    if method != RESTARTED_SWARM:
        if budget is None:
            budget = sizes.budget if sizes is not None and sizes.budget else DEFAULT_BUDGET
        return _search_worst_case(
            scenario, space, method, budget, options, seed, bound_tol, progress
        )
    if budget is not None or options is not None:
        raise ValueError(
            f"method = {RESTARTED_SWARM!r} takes its sizes from profile/sizes, not "
            f"budget/options; for a budget use one of {tuple(search.OPTIMIZERS)}"
        )
    sizes = get_profile("paper").worst_case if sizes is None else sizes
    swarm = pso.SwarmOptions() if swarm is None else swarm
    return _swarm_worst_case(scenario, space, sizes, seed, swarm, bound_tol, progress)


def _objective(scenario, space):
    """ψ of the batched simulator at rows of free parameters (NaN: not a result)."""

    def objective(x):
        return simulate_psi(scenario, space.values(x), space.names)

    return objective


def _counts(out: xr.Dataset, rows) -> xr.Dataset:
    """Integer scalars ``(name, value, long_name)`` of the schema, unit 1."""
    for k, v, ln in rows:
        out[k] = ((), int(v), {"units": "1", "long_name": ln})
    return out


def _finish(out, scenario, space, x, ranked, what, bound_tol, attrs) -> xr.Dataset:
    """Where the worst point ``x`` lies, the step check of it and the next best points
    ``ranked``, and the provenance ``attrs``: the tail every method shares."""
    free = list(space.free_names)
    out = out.merge(bound_location(x, [space.bounds_of(k) for k in free], free, bound_tol))
    out, step_attrs = _with_step_check(out, scenario, space, ranked, what)
    study, seed, sampler = attrs.pop("study"), attrs.pop("seed"), attrs.pop("sampler")
    attrs = study_provenance(scenario, study, seed=seed, sampler=sampler, **attrs,
                             **space_attrs(space), **step_attrs)
    out.attrs = {k: (v if isinstance(v, int | float | str) else str(v)) for k, v in attrs.items()}
    return out


def _swarm_worst_case(scenario, space, sizes, seed, swarm, bound_tol, progress):
    """:func:`worst_case` by :data:`RESTARTED_SWARM`."""
    restarts, max_iter = sizes.restarts, sizes.max_iter
    n_particles = pso.swarm_size(space.dim, sizes.n_particles)
    if isinstance(restarts, bool) or int(restarts) != restarts or restarts < 1:
        raise ValueError(f"restarts = {restarts} must be an integer >= 1")
    free = space.free_names
    bounds = [space.bounds_of(k) for k in free]
    objective = _objective(scenario, space)
    results = [
        pso.maximize(
            objective,
            bounds,
            n_particles=n_particles,
            max_iter=max_iter,
            seed=seed + r,
            **swarm.as_kwargs(),
            names=list(free),
            progress=progress,
        )
        for r in range(int(restarts))
    ]
    best_r = int(np.argmax([r.fun if np.isfinite(r.fun) else -np.inf for r in results]))
    res = results[best_r]
    worst = statistics.worst_member(simulate(scenario, space.frame(res.x)), scenario.inertia)
    hist, hist_attrs = swarm_history(res)
    out = xr.merge([hist, worst.drop_vars("worst_member")], combine_attrs="override")  # one point
    out = _with_worst_point(out, res, space, free)
    out = _counts(
        out,
        (
            ("n_particles", n_particles, "particles per swarm"),
            ("max_iter", max_iter, "iteration cap"),
            ("n_iterations", res.nit, "iterations at stop"),
            ("n_evaluations", res.n_simulations, "objective evaluations (initial swarm included)"),
            ("n_nonfinite", res.n_nonfinite, "NaN values (diverged particles)"),
            (
                "budget",
                int(restarts) * n_particles * (max_iter + 1),
                "simulation budget: the most simulations the swarms' sizes allow",
            ),
            ("n_simulations", sum(r.n_simulations for r in results), "simulations (all swarms)"),
        ),
    )
    out["method"] = (
        (),
        RESTARTED_SWARM,
        {"units": "1", "long_name": "P1's particle swarm, restarted (best swarm kept)"},
    )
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
        [int(r.n_simulations) for r in results],
        {"units": "1", "long_name": "evaluations of each swarm"},
    )
    out = out.assign_coords(restart=("restart", np.arange(len(results)), rr))
    out["best_restart"] = ((), best_r, {"units": "1", "long_name": "swarm kept"})
    out["stop_reason"] = ((), str(res.stop_reason), {"units": "1", "long_name": "why it stopped"})
    order = np.argsort([-r.fun if np.isfinite(r.fun) else np.inf for r in results])
    attrs = {
        "study": "worst case by particle swarm",
        "seed": int(seed),
        "sampler": RESTARTED_SWARM,
        "restarts": int(restarts),
        **{f"pso_{k}": v for k, v in hist_attrs.items() if k not in ("seed",)},
    }
    return _finish(
        out, scenario, space, res.x, [results[i].x for i in order],
        f"worst case of {scenario.name!r} by particle swarm", bound_tol, attrs,
    )


def _search_worst_case(scenario, space, method, budget, options, seed, bound_tol, progress):
    """:func:`worst_case` by an optimiser of :mod:`aocs_lib.methods.search`."""
    free = list(space.free_names)
    bounds = [space.bounds_of(k) for k in free]
    res = search.search(
        _objective(scenario, space),
        bounds,
        method=method,
        budget=budget,
        seed=seed,
        names=free,
        units=[space.units_of(k) for k in free],
        options=options,
        progress=progress,
    )
    hist = res.history
    # the worst member from the history itself: no extra simulation outside the budget
    params = space.frame(np.stack([hist[k].values for k in free], axis=1))
    members = space.to_dataset(params)
    members["psi"] = ("member", hist["psi"].values)
    members["status"] = ("member", np.where(np.isfinite(hist["psi"].values), 0, 1))
    worst = statistics.worst_member(members, scenario.inertia)
    h = hist.drop_vars(free)
    h["position"] = (
        ("simulation", "parameter"),
        np.stack([hist[k].values for k in free], axis=1),
        {
            "units": "per parameter (see parameter_units)",
            "long_name": "parameters of each simulation",
        },
    )
    hist_attrs = dict(h.attrs)
    h.attrs = {}
    out = xr.merge([h, worst.drop_vars("worst_member")], combine_attrs="override")
    opt = search.OPTIMIZERS[method]
    pop = int(opt.population(len(free), **dict(options or {})))
    out = _with_worst_point(out, res, space, free)
    n_calls = int(hist["batch"].values.max()) + 1 if res.n_simulations else 0
    out = _counts(
        out,
        (
            ("n_particles", pop, "population of the method's first objective call"),
            (
                "max_iter",
                -(-budget // pop) - 1,
                "objective calls after the first that the budget allows at that population",
            ),
            ("n_iterations", max(n_calls - 1, 0), "objective calls after the first"),
            ("n_evaluations", res.n_simulations, "simulations (objective rows)"),
            ("n_nonfinite", res.n_nonfinite, "NaN values (diverged runs)"),
            ("budget", budget, "simulation budget"),
            ("n_simulations", res.n_simulations, "simulations (objective rows)"),
        ),
    )
    out["method"] = ((), method, {"units": "1", "long_name": opt.description})
    out["stop_reason"] = ((), res.stop_reason, {"units": "1", "long_name": "why it stopped"})
    pos = np.stack([hist[k].values for k in free], axis=1)
    psi_h = np.where(np.isfinite(hist["psi"].values), hist["psi"].values, -np.inf)
    ranked = pos[np.argsort(-psi_h, kind="stable")]
    _, first = np.unique(ranked, axis=0, return_index=True)  # distinct points, best first
    best = ranked[np.sort(first)]
    x = np.asarray(res.x, dtype=float)
    best = best[~np.all(best == x, axis=1)]
    attrs = {
        "study": f"worst case by {method}",
        "seed": int(seed),
        "sampler": method,
        **{f"search_{k}": v for k, v in hist_attrs.items() if k not in ("seed",)},
    }
    return _finish(
        out, scenario, space, x, np.vstack([x[None], best]),
        f"worst case of {scenario.name!r} by {method}", bound_tol, attrs,
    )


def bound_location(x, bounds, names, bound_tol: float = BOUND_TOL) -> xr.Dataset:
    """Which parameters of ``x`` sit at a bound, and what part of the box that is.

    Parameters
    ----------
    x : (n,) array
        A point of the box (NaN: unknown).
    bounds : sequence of (lo, hi)
    names : sequence of str
    bound_tol : float
        Fraction of each range within which a parameter counts as at its bound.

    Returns
    -------
    Dataset
        ``at_bound`` (parameter): -1 at the lower bound, +1 at the upper, 0 inside;
        ``n_at_bound``; ``location``: ``"corner"`` (all at bounds), ``"edge"`` (all
        but one), ``"face"`` (some at bounds, two or more inside) or ``"interior"``
        (none); ``bound_tol``.
    """
    if not (np.isfinite(bound_tol) and 0.0 <= bound_tol < 0.5):
        raise ValueError(f"bound_tol = {bound_tol!r}; expected a fraction in [0, 0.5)")
    b = np.asarray(bounds, dtype=float).reshape(-1, 2)
    x = np.asarray(x, dtype=float)
    u = (x - b[:, 0]) / (b[:, 1] - b[:, 0])
    at = np.where(u <= bound_tol, -1, np.where(u >= 1.0 - bound_tol, 1, 0))
    at = np.where(np.isfinite(u), at, 0)
    n_at, n = int(np.count_nonzero(at)), len(at)
    if not np.isfinite(u).all():
        where = "unknown"
    elif n_at == n:
        where = "corner"
    elif n_at == n - 1:
        where = "edge"
    elif n_at == 0:
        where = "interior"
    else:
        where = "face"
    return xr.Dataset(
        {
            "at_bound": (
                "parameter",
                at.astype(int),
                {
                    "units": "1",
                    "long_name": f"-1: at the lower bound, +1: at the upper, 0: inside "
                    f"(within {bound_tol:g} of the range)",
                },
            ),
            "n_at_bound": ((), n_at, {"units": "1", "long_name": "parameters at a bound"}),
            "location": (
                (),
                where,
                {"units": "1", "long_name": "corner, edge, face or interior of the box"},
            ),
            "bound_tol": (
                (),
                float(bound_tol),
                {"units": "1", "long_name": "fraction of the range counted as at a bound"},
            ),
        },
        coords={"parameter": ("parameter", np.array(list(names), dtype=object))},
    )


def _symbol(name: str) -> str:
    from aocs_lib.parameters import label

    return label(name).split(" [")[0]


_WHERE = {
    "corner": "at a corner of",
    "edge": "on an edge of",
    "face": "on a face of",
    "interior": "inside",
}


def statement(
    worst: xr.Dataset,
    *,
    corners: xr.Dataset | None = None,
    ensemble: xr.Dataset | None = None,
    confidence: float = 0.99,
    p: float = 0.01,
) -> dict:
    """The statement a user can sign: the worst case found beside the corner maximum and
    the ensemble maximum with its Wilks and DKW guarantees, and where it lies.

    Parameters
    ----------
    worst : Dataset
        One case of :func:`worst_case`.
    corners : Dataset, optional
        :func:`~aocs_lib.studies.corners.corner_sweep` of the same space (``psi``,
        ``status`` over ``corner``).
    ensemble : Dataset, optional
        An ensemble of independent uniform draws of the same space: its members
        (``psi``, ``status``) or one case of
        :func:`~aocs_lib.studies.ensembles.ensembles`' summary (``psi_max``,
        ``n_members``).
    confidence : float
        Confidence of the Wilks statement.
    p : float
        One minus the confidence of the DKW band.

    Returns
    -------
    dict
        ``psi_worst``, ``method``, ``n_simulations``, ``location``, ``at_lower``,
        ``at_upper``, ``inside`` (parameter names), ``corner_max`` and ``corner_margin``
        (ψ_worst − corner max) [deg], ``ensemble_max``, ``ensemble_n``,
        ``wilks_quantile``, ``dkw_epsilon``, ``consistent`` (ψ_worst is at least every
        sampled maximum), and ``text``.

    References
    ----------
    Wilks (1941), Ann. Math. Stat. 12, 91; Dvoretzky, Kiefer & Wolfowitz (1956) with
    Massart's constant (P1 eqs. 9-12).
    """
    psi = float(worst["psi_worst"])
    names = [str(n) for n in worst["parameter"].values]
    x = worst["x_worst"].values
    at = (
        worst["at_bound"].values
        if "at_bound" in worst
        else bound_location(x, np.stack([worst["lower"].values, worst["upper"].values], 1), names)[
            "at_bound"
        ].values
    )
    units = [str(u) for u in worst["parameter_units"].values]
    method = str(worst["method"].values)
    n_sim = int(worst["n_simulations"])
    where = str(worst["location"].values) if "location" in worst else "unknown"
    parts = []
    for n, v, a, u in zip(names, x, at, units, strict=True):
        tag = {-1: "lower bound", 1: "upper bound", 0: "inside"}[int(a)]
        parts.append(f"{_symbol(n)} = {v:+.4g} {'' if u == '1' else u} ({tag})".replace("  ", " "))
    out = {
        "psi_worst": psi,
        "method": method,
        "n_simulations": n_sim,
        "location": where,
        "at_lower": [n for n, a in zip(names, at, strict=True) if a == -1],
        "at_upper": [n for n, a in zip(names, at, strict=True) if a == 1],
        "inside": [n for n, a in zip(names, at, strict=True) if a == 0],
    }
    lines = [
        f"Worst case found: psi = {psi:.2f} deg by {method} in {n_sim} simulations, at "
        + ", ".join(parts)
        + ".",
        f"It lies {_WHERE.get(where, 'at an unknown place of')} the box: "
        f"{len(out['at_lower']) + len(out['at_upper'])} of {len(names)} parameters "
        f"at a bound"
        + (f", {', '.join(_symbol(n) for n in out['inside'])} inside." if out["inside"] else "."),
    ]
    sampled = []
    if corners is not None:
        cpsi = psi_or_nan(corners)
        cmax = float(np.nanmax(cpsi)) if np.isfinite(cpsi).any() else float("nan")
        out["corner_max"], out["corner_margin"] = cmax, psi - cmax
        sampled.append(cmax)
        lines.append(
            f"Largest psi over the {cpsi.size} corners: {cmax:.2f} deg "
            f"(worst case found {psi - cmax:+.2f} deg from it)."
        )
    if ensemble is not None:
        if "psi_max" in ensemble:
            emax, n = float(ensemble["psi_max"]), int(ensemble["n_members"])
        else:
            epsi = psi_or_nan(ensemble)
            emax, n = float(np.nanmax(epsi)), int(epsi.size)
        w = statistics.wilks_statement(n, confidence, emax)
        eps = dkw_epsilon(n, p)
        out.update(ensemble_max=emax, ensemble_n=n, wilks_quantile=w["quantile"], dkw_epsilon=eps)
        sampled.append(emax)
        lines.append(
            f"Ensemble of {n} independent uniform draws: maximum {emax:.2f} deg. With "
            f"{100 * confidence:g} % confidence it bounds the {100 * w['quantile']:.3f} % "
            f"quantile of psi (first-order one-sided Wilks), and the empirical CDF of psi "
            f"is within {eps:.4f} of the true one everywhere with {100 * (1 - p):g} % "
            f"confidence (DKW)."
        )
    out["consistent"] = bool(all(psi >= v for v in sampled if np.isfinite(v)))
    if sampled:
        lines.append(
            "The worst case found is at least every sampled maximum."
            if out["consistent"]
            else "The worst case found is BELOW a sampled maximum: the search stopped short."
        )
    lines.append(
        "A search gives a lower bound of the true worst case over the box; the ensemble "
        "bounds a quantile, not the worst case."
    )
    out["text"] = "\n".join(lines)
    return out
