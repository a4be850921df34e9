"""Worst-case search over a box under an exact budget of simulations, any optimiser.

One interface for every optimiser: a *batch* objective ``fun(x) -> values`` (``x`` of
shape ``(m, n_dim)`` in the units of ``bounds``, values of shape ``(m,)``; a batched
simulator evaluates the whole population in one call), the box, a budget counted in
objective rows (simulations), a seed, and a :class:`SearchResult` whose ``history``
holds every simulation in the order it was run. :func:`search` *maximises*; NaN (a
diverged run) is kept in the history and never preferred by the optimiser.

The optimisers are data (:data:`OPTIMIZERS`: name -> :class:`Optimizer` with its
callable, description, population and whether it starts from the corners), so a new
one is one function and one entry. Every optimiser works in the unit cube
``u = (x - lo) / (hi - lo)``; its settings therefore mean the same thing for every
parameter whatever its units.

Every search also has an ask/tell form (:class:`AskTell`: the rows to simulate, then
their values), and :func:`run_together` runs many of them in lockstep, the populations
of all in one objective call per round, each history the one it has alone.

The budget is exact: every objective row is counted, a batch that would overrun the
budget is cut to what is left, and the optimiser is stopped (an internal exception)
as soon as the budget is spent. A method that ends before its budget (DIRECT at its
volume tolerance, a converged swarm with nothing left to restart) leaves
``stop_reason = "finished"``.

References
----------
Hansen & Ostermeier (2001), Evol. Comput. 9, 159 (CMA-ES); Auger & Hansen (2005),
CEC 2005, 1769 (IPOP restarts); Storn & Price (1997), J. Glob. Optim. 11, 341
(differential evolution); Jones, Perttunen & Stuckman (1993), J. Optim. Theory Appl.
79, 157 (DIRECT); Xiang et al. (1997), Physica A 233, 686 (dual annealing); Sobol'
(1967) and Owen (1998) (scrambled Sobol' points); Kennedy & Eberhart (1995) and P1 §6
(particle swarm, :mod:`aocs_lib.methods.pso`).
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import xarray as xr
from scipy import optimize
from scipy.stats import qmc

from aocs_lib.methods import pso
from aocs_lib.methods.pso import check_box
from aocs_lib.progress import tqdm

__all__ = [
    "AskTell",
    "OPTIMIZERS",
    "Optimizer",
    "SearchResult",
    "check_box",
    "corner_points",
    "run_together",
    "search",
]

#: largest number of free parameters whose 2^d corners a corner-start optimiser visits
MAX_CORNER_DIM = 12


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search`.

    Attributes
    ----------
    method : str
        Name of the optimiser (a key of :data:`OPTIMIZERS`).
    x : (n_dim,) array
        Parameters of the largest finite value found, in the units of ``bounds``
        (NaN if no simulation gave a finite value).
    fun : float
        That largest value (``-inf`` if none was finite).
    n_simulations : int
        Objective rows evaluated, ``<= budget``.
    budget : int
        The budget asked for [simulations].
    seed : int
        Seed of every random draw of the run.
    stop_reason : {"budget", "finished"}
        ``"budget"``: stopped when the budget was spent; ``"finished"``: the method
        ended on its own first (a deterministic method at its tolerance).
    n_nonfinite : int
        Simulations that returned NaN or +-inf.
    history : xarray.Dataset
        Dimension ``simulation`` (0 .. n_simulations - 1, in evaluation order): one
        variable per parameter (units as given), the objective (``value_name``, NaN
        kept), ``best_so_far`` (running maximum of the finite values), ``batch``
        (objective call the row came in), ``stage`` (``"corners"``, ``"cma 0"``,
        ``"polish"``, ...), ``wall_s`` (seconds the search had spent at the end of the
        row's batch: since it began for :func:`search`, its own optimiser time and its
        share of the simulator for :class:`AskTell`); ``lower``/``upper`` over
        ``parameter``; settings in attrs.
    """

    method: str
    x: np.ndarray
    fun: float
    n_simulations: int
    budget: int
    seed: int
    stop_reason: str
    n_nonfinite: int
    history: xr.Dataset = field(repr=False)


@dataclass(frozen=True)
class Optimizer:
    """One optimiser of :data:`OPTIMIZERS`.

    Attributes
    ----------
    name : str
        Registry key.
    run : callable
        ``run(evaluate, n_dim, rng, **options)``: drives ``evaluate(u) -> values`` (a
        batch in the unit cube, ``u`` of shape ``(m, n_dim)``, values to *minimise*,
        finite) until it returns or the budget stops it.
    description : str
        One line: what it does and its settings.
    population : callable
        ``population(n_dim, **options) -> int``: the size of its first batch; the
        budget must cover at least that.
    corner_starts : bool
        Whether it spends its first ``2**n_dim`` simulations on the corners and
        starts from the best of them.
    batched : bool
        Whether it evaluates populations in one call (else one point per call).
    deterministic : bool
        Whether the seed is ignored (the same run for every seed).
    """

    name: str
    run: Callable = field(repr=False)
    description: str
    population: Callable = field(repr=False)
    corner_starts: bool = False
    batched: bool = True
    deterministic: bool = False


class _BudgetSpent(Exception):
    """Raised inside an optimiser when the budget is spent (caught by :func:`search`)."""


class _Ledger:
    """Counts, records and scales every objective row of one search (internal)."""

    def __init__(self, fun, lo, hi, budget, progress, clock=None):
        self.fun, self.lo, self.hi, self.budget = fun, lo, hi, int(budget)
        self.limit = self.budget
        self.rows_u, self.values, self.batches, self.stages, self.walls = [], [], [], [], []
        self.n, self.n_batches, self.stage = 0, 0, ""
        t0 = time.perf_counter()
        self.clock = (lambda: time.perf_counter() - t0) if clock is None else clock
        self.best = -np.inf
        self.worst_internal = 0.0
        self.bar = tqdm(total=self.budget, disable=not progress, desc="search", unit="sim")

    def physical(self, u):
        # clip again: lo + 1 * (hi - lo) can round past hi
        return np.clip(self.lo + u * (self.hi - self.lo), self.lo, self.hi)

    def __call__(self, u):
        """Values to minimise (``-fun``; non-finite replaced) of the rows of ``u``."""
        u = np.clip(np.atleast_2d(np.asarray(u, dtype=float)), 0.0, 1.0)
        left = self.limit - self.n
        if left <= 0:
            raise _BudgetSpent
        cut = u.shape[0] > left
        u = u[:left]
        x = self.physical(u)
        raw = np.asarray(self.fun(x.copy()), dtype=float)
        if raw.shape != (x.shape[0],):
            raise ValueError(
                f"fun returned an array of shape {raw.shape}; expected ({x.shape[0]},) "
                f"for a batch of shape {x.shape}"
            )
        wall = self.clock()
        m = x.shape[0]
        self.rows_u.append(u.copy())
        self.values.append(raw.copy())
        self.batches.append(np.full(m, self.n_batches))
        self.stages.extend([self.stage] * m)
        self.walls.append(np.full(m, wall))
        self.n += m
        self.n_batches += 1
        finite = np.isfinite(raw)
        if finite.any():
            self.best = max(self.best, float(raw[finite].max()))
        self.bar.update(m)
        internal = -raw
        if finite.any():
            self.worst_internal = max(self.worst_internal, float(internal[finite].max()))
        # a diverged run is never preferred: worse than every finite value seen
        internal = np.where(finite, internal, self.worst_internal + 1.0)
        if cut:
            raise _BudgetSpent
        return internal

    def close(self):
        self.bar.close()


# ----------------------------------------------------------------------------- inputs
def corner_points(n_dim: int) -> np.ndarray:
    """The ``2**n_dim`` corners of the unit cube, ``(2**n_dim, n_dim)``, first coordinate
    slowest, lower bound first (the order of
    :meth:`~aocs_lib.space.ParameterSpace.corners`)."""
    if n_dim > MAX_CORNER_DIM:
        raise ValueError(
            f"{n_dim} free parameters have 2^{n_dim} corners; corner starts allow at most "
            f"{MAX_CORNER_DIM} free parameters"
        )
    k = np.arange(2**n_dim)[:, None]
    return ((k >> np.arange(n_dim - 1, -1, -1)[None, :]) & 1).astype(float)


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} = {value!r}; expected an integer >= {minimum}")
    return int(value)


# ----------------------------------------------------------------------------- adapters
def _children(rng, n):
    """``n`` independent generators drawn from ``rng`` (reproducible streams)."""
    return [np.random.default_rng(s) for s in rng.bit_generator.seed_seq.spawn(n)]


def _run_random(evaluate, n_dim, rng, batch=50):
    """Uniform random points in batches of ``batch``."""
    while True:
        evaluate(rng.random((batch, n_dim)))


def _run_sobol(evaluate, n_dim, rng, batch=64):
    """Scrambled Sobol' points (Owen scrambling), in batches of ``batch`` (a power of 2)."""
    sampler = qmc.Sobol(n_dim, scramble=True, rng=rng)
    while True:
        evaluate(sampler.random(batch))


def _run_pso(
    evaluate,
    n_dim,
    rng,
    n_particles=None,
    max_iter=pso.MAX_ITER,
    tol=pso.TOL,
    patience=pso.PATIENCE,
    radius=pso.RADIUS,
):
    """Particle swarms (:func:`aocs_lib.methods.pso.minimize`), restarted with a fresh
    seed whenever one converges, until the budget is spent."""
    n = pso.swarm_size(n_dim, n_particles)
    for r in range(10**6):
        (child,) = _children(rng, 1)
        evaluate.stage = f"swarm {r}"
        pso.minimize(
            evaluate,
            [(0.0, 1.0)] * n_dim,
            n_particles=n,
            max_iter=max_iter,
            seed=child,
            tol=tol,
            patience=patience,
            radius=radius,
        )


def _pso_particles(n_dim, n_particles=None, **_):
    return pso.swarm_size(n_dim, n_particles)


def _cma_popsize(n_dim, popsize=None, **_):
    return int(4 + math.floor(3 * math.log(n_dim))) if popsize is None else int(popsize)


def _cma_run(evaluate, n_dim, rng, x0, sigma0, popsize, tolfun):
    """One CMA-ES run by ask/tell in the unit cube (bounds by ``BoundTransform``)."""
    import cma

    opts = {
        "bounds": [0.0, 1.0],
        "popsize": popsize,
        "seed": np.nan,  # "do nothing" with numpy's global state: draws come from randn
        "randn": lambda lam, n: rng.standard_normal((lam, n)),
        "verbose": -9,
        "tolfun": tolfun,
        "tolx": 1e-6,
    }
    es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=float), float(sigma0), opts)
    while not es.stop():
        X = es.ask()
        es.tell(X, evaluate(np.asarray(X)).tolist())


def _run_cmaes(evaluate, n_dim, rng, popsize=None, sigma0=0.3, tolfun=1e-6, inc_popsize=2):
    """IPOP-CMA-ES: runs from uniform random starts, population multiplied by
    ``inc_popsize`` at each restart, until the budget is spent."""
    lam = _cma_popsize(n_dim, popsize)
    for r in range(10**6):
        (child,) = _children(rng, 1)
        evaluate.stage = f"cma {r}"
        _cma_run(evaluate, n_dim, child, child.random(n_dim), sigma0, lam, tolfun)
        lam *= inc_popsize


def _run_cmaes_corners(evaluate, n_dim, rng, popsize=None, sigma0=0.2, tolfun=1e-6, inc_popsize=2):
    """The 2^d corners first; then IPOP-CMA-ES whose restart ``r`` starts at the
    ``r``-th best corner."""
    corners = corner_points(n_dim)
    evaluate.stage = "corners"
    values = evaluate(corners)
    order = np.argsort(values, kind="stable")  # internal values are minimised
    lam = _cma_popsize(n_dim, popsize)
    for r in range(10**6):
        (child,) = _children(rng, 1)
        evaluate.stage = f"cma {r}"
        _cma_run(evaluate, n_dim, child, corners[order[r % order.size]], sigma0, lam, tolfun)
        lam *= inc_popsize


def _edge_points(corners, n_dim, steps):
    """From each corner, every parameter alone moved inward by each of ``steps``
    (fractions of its range): points on the edges that leave the corner."""
    pts = []
    for c in corners:
        for k in range(n_dim):
            for s in steps:
                p = c.copy()
                p[k] = abs(c[k] - s)
                pts.append(p)
    return np.array(pts).reshape(-1, n_dim)


def _run_cmaes_edges(
    evaluate,
    n_dim,
    rng,
    top=3,
    steps=(0.03, 0.1, 0.25),
    popsize=None,
    sigma0=0.05,
    sigma_global=0.3,
    tolfun=1e-6,
    inc_popsize=2,
):
    """The 2^d corners; then the edges of the ``top`` best corners (each parameter alone
    moved inward by each of ``steps``); then IPOP-CMA-ES, restarts alternating between
    local (even ``r``: from the ``r/2``-th best of those points, step ``sigma0``) and global
    (odd ``r``: from a uniform random start, step ``sigma_global``), so that an interior
    maximum far from every corner is not missed for ever."""
    corners = corner_points(n_dim)
    evaluate.stage = "corners"
    v_c = evaluate(corners)
    best = corners[np.argsort(v_c, kind="stable")[:top]]
    edges = _edge_points(best, n_dim, steps)
    evaluate.stage = "edges"
    v_e = evaluate(edges)
    starts = np.concatenate([corners, edges])
    order = np.argsort(np.concatenate([v_c, v_e]), kind="stable")
    lam = _cma_popsize(n_dim, popsize)
    for r in range(10**6):
        (child,) = _children(rng, 1)
        if r % 2:  # global: the worst case may be inside, far from every corner
            evaluate.stage = f"cma {r} (global)"
            x0, sigma = child.random(n_dim), sigma_global
        else:
            evaluate.stage = f"cma {r}"
            x0, sigma = starts[order[(r // 2) % order.size]], sigma0
        _cma_run(evaluate, n_dim, child, x0, sigma, lam, tolfun)
        lam *= inc_popsize


def _unique_edges(corners):
    """The edges leaving each of ``corners`` (rows of 0/1), each edge once: ``(corner,
    k)`` pairs, the corner the first of ``corners`` the edge leaves, in that order."""
    seen, out = set(), []
    for c in corners:
        for k in range(c.size):
            key = (k, tuple(np.delete(c, k)))
            if key not in seen:
                seen.add(key)
                out.append((c, k))
    return out


def _on_edge(corner, k, t):
    """Points of the edge leaving ``corner`` along parameter ``k``, at the fractions
    ``t`` of its range from the corner: ``(len(t), n_dim)``."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p = np.repeat(corner[None, :], t.size, axis=0)
    p[:, k] = np.abs(corner[k] - t)
    return p


def _line_search(evaluate, corner, k, known_t, known_v, half_width, n_dense, rng, xatol):
    """Refine one edge: ``n_dense`` stratified points within ``half_width`` of the best
    point known on it, then a bounded Brent search (golden section and parabolic steps,
    scipy ``minimize_scalar``) between the best point on the edge and its two
    neighbours (``known_t``, ``known_v``: fractions along the edge and internal values
    of the points already run on it)."""
    t_best = known_t[int(np.argmin(known_v))]
    lo, hi = max(0.0, t_best - half_width), min(1.0, t_best + half_width)
    t = lo + (np.arange(n_dense) + rng.random(n_dense)) * (hi - lo) / n_dense
    v = evaluate(_on_edge(corner, k, t))
    t_all = np.concatenate([known_t, t])
    v_all = np.concatenate([known_v, v])
    order = np.argsort(t_all, kind="stable")
    t_all, v_all = t_all[order], v_all[order]
    j = int(np.argmin(v_all))
    a = t_all[j - 1] if j > 0 else 0.0
    b = t_all[j + 1] if j + 1 < t_all.size else 1.0
    if b - a <= 2 * xatol:
        return
    optimize.minimize_scalar(
        lambda s: float(evaluate(_on_edge(corner, k, s))[0]),
        bounds=(a, b),
        method="bounded",
        options={"xatol": xatol},
    )


def _run_cmaes_lines(
    evaluate,
    n_dim,
    rng,
    top=4,
    near=0.03,
    n_scan=3,
    n_lines=3,
    n_dense=10,
    xatol=1e-3,
    popsize=None,
    sigma0=0.05,
    sigma_global=0.3,
    tolfun=1e-6,
    inc_popsize=2,
):
    """Corners, edge scans, line searches, then IPOP-CMA-ES.

    1. The 2^d corners.
    2. Every edge leaving the ``top`` best corners (each edge once): a point ``near``
       (a fraction of the range) from each of those corners, and ``n_scan`` stratified
       random points along the edge (one uniform in each ``1/n_scan`` of it).
    3. On the ``n_lines`` edges with the best scanned point: ``n_dense`` stratified
       points within ``1/n_scan`` of the range either side of that point, then a
       bounded Brent line search (to ``xatol``) around the best of them.
    4. IPOP-CMA-ES from the best points so far, as ``cmaes_edges`` (restarts
       alternating local, ``sigma0``, and global, ``sigma_global``).

    The maximum of ψ found on P1's scenario beyond P1 with 7 free parameters is a
    narrow peak in the middle of an edge of the 4th-best corner (docs/worst_case.md):
    steps 2-3 look along every edge of the best corners, not only near them.
    """
    corners = corner_points(n_dim)
    evaluate.stage = "corners"
    v_c = evaluate(corners)
    best = corners[np.argsort(v_c, kind="stable")[:top]]
    edges = _unique_edges(best)
    near_pts = np.concatenate([_on_edge(c, k, near) for c in best for k in range(n_dim)])
    scan_t = (np.arange(n_scan)[None, :] + rng.random((len(edges), n_scan))) / n_scan
    scan_pts = np.concatenate([_on_edge(c, k, t) for (c, k), t in zip(edges, scan_t, strict=True)])
    evaluate.stage = "edges"
    evaluate(near_pts)
    v_s = evaluate(scan_pts).reshape(len(edges), n_scan)
    evaluate.stage = "lines"
    index = {tuple(c): i for i, c in enumerate(corners)}
    for e in np.argsort(v_s.min(axis=1), kind="stable")[:n_lines]:
        c, k = edges[e]
        other = c.copy()
        other[k] = 1.0 - c[k]
        known_t = np.concatenate([[0.0, 1.0], scan_t[e]])
        known_v = np.concatenate([[v_c[index[tuple(c)]], v_c[index[tuple(other)]]], v_s[e]])
        _line_search(evaluate, c, k, known_t, known_v, 1.0 / n_scan, n_dense, rng, xatol)
    # every point so far (the ledger's record), best first: the local restarts' starts
    u_all = np.concatenate(evaluate.rows_u)
    v_all = -np.concatenate(evaluate.values)
    v_all = np.where(np.isfinite(v_all), v_all, np.inf)
    order = np.argsort(v_all, kind="stable")
    lam = _cma_popsize(n_dim, popsize)
    for r in range(10**6):
        (child,) = _children(rng, 1)
        if r % 2:
            evaluate.stage = f"cma {r} (global)"
            x0, sigma = child.random(n_dim), sigma_global
        else:
            evaluate.stage = f"cma {r}"
            x0, sigma = u_all[order[(r // 2) % order.size]], sigma0
        _cma_run(evaluate, n_dim, child, x0, sigma, lam, tolfun)
        lam *= inc_popsize


def _de_population(n_dim, popsize=6, **_):
    return int(popsize) * n_dim


def _run_de(
    evaluate,
    n_dim,
    rng,
    popsize=6,
    mutation=(0.5, 1.0),
    recombination=0.7,
    tol=0.01,
    strategy="best1bin",
):
    """scipy's differential evolution (vectorised: one call per generation, population
    ``popsize * n_dim``, Latin-hypercube start, no polish), restarted on convergence."""
    for r in range(10**6):
        (child,) = _children(rng, 1)
        evaluate.stage = f"de {r}"
        optimize.differential_evolution(
            lambda u: evaluate(np.asarray(u).T),
            [(0.0, 1.0)] * n_dim,
            strategy=strategy,
            maxiter=10**6,
            popsize=popsize,
            tol=tol,
            mutation=mutation,
            recombination=recombination,
            rng=child,
            polish=False,
            init="latinhypercube",
            updating="deferred",
            vectorized=True,
        )


def _run_direct(evaluate, n_dim, rng, locally_biased=True, eps=1e-4):
    """scipy's DIRECT (one point per call; deterministic: the seed is not used)."""
    evaluate.stage = "direct"
    optimize.direct(
        lambda u: float(evaluate(u[None, :])[0]),
        [(0.0, 1.0)] * n_dim,
        maxfun=10**7,
        maxiter=10**6,
        locally_biased=locally_biased,
        eps=eps,
        vol_tol=0.0,
        len_tol=1e-9,
    )


def _run_dual_annealing(evaluate, n_dim, rng, maxiter=10**6):
    """scipy's dual annealing (one point per call) with its L-BFGS-B local search."""
    evaluate.stage = "dual annealing"
    optimize.dual_annealing(
        lambda u: float(evaluate(u[None, :])[0]),
        [(0.0, 1.0)] * n_dim,
        maxiter=maxiter,
        maxfun=10**9,
        rng=rng,
    )


def _one(n_dim, **_):
    return 1


def _fixed(n):
    def population(n_dim, batch=n, **_):
        return int(batch)

    return population


def _corner_population(n_dim, **_):
    return 2**n_dim


def _optimizers(*items: Optimizer) -> MappingProxyType:
    return MappingProxyType({o.name: o for o in items})


#: the optimisers :func:`search` knows, by name
OPTIMIZERS = _optimizers(
    Optimizer(
        "random",
        _run_random,
        "uniform random points in batches of 50 (baseline)",
        _fixed(50),
    ),
    Optimizer(
        "sobol",
        _run_sobol,
        "scrambled Sobol' points in batches of 64 (baseline)",
        _fixed(64),
    ),
    Optimizer(
        "pso",
        _run_pso,
        f"particle swarm of aocs_lib.methods.pso ({pso.swarm_size(0)} + 2d particles unless "
        f"n_particles, {pso.MAX_ITER} iterations, P1's stopping rule), restarted with a fresh "
        "seed on convergence",
        _pso_particles,
    ),
    Optimizer(
        "cmaes",
        _run_cmaes,
        "IPOP-CMA-ES (cma): uniform random start, sigma0 = 0.3 of the range, "
        "population 4 + 3 ln d doubled at each restart",
        _cma_popsize,
    ),
    Optimizer(
        "cmaes_corners",
        _run_cmaes_corners,
        "the 2^d corners, then IPOP-CMA-ES restarted from the best, second best, ... corner "
        "(sigma0 = 0.2 of the range)",
        _corner_population,
        corner_starts=True,
    ),
    Optimizer(
        "cmaes_edges",
        _run_cmaes_edges,
        "the 2^d corners, then the edges of the 3 best (each parameter alone moved inward by "
        "3, 10 and 25 % of its range), then IPOP-CMA-ES, restarts alternating local (from the "
        "best, second best, ... of those points, sigma0 = 0.05 of the range) and global "
        "(uniform random start, sigma0 = 0.3)",
        _corner_population,
        corner_starts=True,
    ),
    Optimizer(
        "cmaes_lines",
        _run_cmaes_lines,
        "the 2^d corners; every edge of the 4 best scanned (3 % from each of those corners "
        "and 3 stratified points); line searches (10 stratified points, then bounded Brent) "
        "on the 3 best edges; then IPOP-CMA-ES as cmaes_edges",
        _corner_population,
        corner_starts=True,
    ),
    Optimizer(
        "de",
        _run_de,
        "differential evolution (scipy, best1bin, population 6d, vectorised, no polish), "
        "restarted on convergence",
        _de_population,
    ),
    Optimizer(
        "direct",
        _run_direct,
        "DIRECT (scipy, locally biased), one point per call; deterministic",
        _one,
        batched=False,
        deterministic=True,
    ),
    Optimizer(
        "dual_annealing",
        _run_dual_annealing,
        "dual annealing (scipy) with L-BFGS-B local search, one point per call",
        _one,
        batched=False,
    ),
)


# ----------------------------------------------------------------------------- search
def _polish(evaluate, u0):
    """Bounded Nelder-Mead from ``u0`` in the unit cube, one point per call."""
    evaluate.stage = "polish"
    optimize.minimize(
        lambda u: float(evaluate(u[None, :])[0]),
        np.asarray(u0, dtype=float),
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * u0.size,
        options={"maxfev": 10**9, "xatol": 1e-6, "fatol": 1e-8, "adaptive": True},
    )


def search(
    fun: Callable[[np.ndarray], np.ndarray],
    bounds: Sequence[tuple[float, float]],
    *,
    method: str = "cmaes",
    budget: int = 300,
    seed: int = 0,
    names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    limits: Mapping | None = None,
    polish: float = 0.0,
    options: Mapping | None = None,
    value_name: str = "psi",
    value_units: str = "deg",
    progress: bool = False,
) -> SearchResult:
    """Maximise a batch objective over a box with one optimiser of :data:`OPTIMIZERS`.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> values``: ``x`` an ``(m, n_dim)`` array in the units of ``bounds``,
        ``values`` of shape ``(m,)`` (NaN for a run that failed). Batched optimisers
        call it once per population.
    bounds : sequence of (lo, hi)
        The box, one pair per parameter, finite, ``lo < hi``.
    method : str
        A key of :data:`OPTIMIZERS`.
    budget : int
        Most objective rows (simulations) to spend, at least one population of the
        method (``OPTIMIZERS[method].population(n_dim)``).
    seed : int
        Seed of every random draw (``numpy.random.SeedSequence(seed)``): the same seed
        gives the same history bit for bit.
    names, units : sequence of str, optional
        Parameter names and units for the history (default ``x0 ..`` and ``"1"``).
    limits : mapping of name to (lo, hi), optional
        Allowed range of each parameter (e.g. the parameter registry's); bounds
        outside it raise.
    polish : float
        Fraction of the budget, in ``[0, 1)``, kept for a bounded Nelder-Mead polish
        from the best point at the end (0: none).
    options : mapping, optional
        Settings of the optimiser (keywords of its function, e.g. ``{"popsize": 12}``
        for CMA-ES, ``{"n_particles": 24, "max_iter": 150}`` for the swarm).
    value_name, value_units : str
        Name and unit of the objective in the history.
    progress : bool
        Show a ``tqdm`` bar over the budget.

    Returns
    -------
    SearchResult

    Raises
    ------
    ValueError
        An unknown method (naming the known ones), a budget smaller than one
        population, bad bounds or bounds outside ``limits``, a bad seed or polish, or
        ``fun`` returning the wrong shape.
    TypeError
        If ``fun`` is not callable.
    """
    if not callable(fun):
        raise TypeError(f"fun must be callable, got {type(fun).__name__}")
    plan = _plan(
        bounds,
        method,
        budget,
        seed,
        names,
        units,
        limits,
        polish,
        options,
        value_name,
        value_units,
    )
    return _execute(plan, fun, progress)


@dataclass(frozen=True)
class _Plan:
    """A validated search: what :func:`search` and :class:`AskTell` run (internal)."""

    opt: Optimizer
    box: np.ndarray
    names: list
    units: list
    budget: int
    main_budget: int
    seed: int
    options: dict
    polish: float
    value_name: str
    value_units: str


def _plan(
    bounds, method, budget, seed, names, units, limits, polish, options, value_name, value_units
) -> _Plan:
    """Check every input of a search (the errors of :func:`search`) and return its plan."""
    if method not in OPTIMIZERS:
        raise ValueError(f"unknown optimiser {method!r}; expected one of {tuple(OPTIMIZERS)}")
    opt = OPTIMIZERS[method]
    b, names = check_box(bounds, names, limits)
    n_dim = b.shape[0]
    units = ["1"] * n_dim if units is None else [str(u) for u in units]
    if len(units) != n_dim:
        raise ValueError(f"units has {len(units)} entries; expected one per bound ({n_dim})")
    budget = _check_int("budget", budget, 1)
    seed = _check_int("seed", seed, 0)
    options = dict(options or {})
    pop = int(opt.population(n_dim, **options))
    if not (np.isfinite(polish) and 0.0 <= polish < 1.0):
        raise ValueError(f"polish = {polish!r}; expected a fraction in [0, 1)")
    main_budget = budget - int(round(polish * budget))
    if main_budget < pop:
        raise ValueError(
            f"budget = {budget} simulations (of which {main_budget} for the search) is smaller "
            f"than one population of {method!r} in {n_dim} dimensions ({pop}); "
            f"expected budget >= {pop}"
        )
    return _Plan(
        opt,
        b,
        names,
        units,
        budget,
        main_budget,
        seed,
        options,
        float(polish),
        value_name,
        value_units,
    )


def _execute(plan: _Plan, fun, progress=False, clock=None) -> SearchResult:
    """Run a plan against ``fun`` (``clock``: seconds spent so far, for ``wall_s``)."""
    lo, hi = plan.box[:, 0], plan.box[:, 1]
    ledger = _Ledger(fun, lo, hi, plan.budget, progress, clock)
    rng = np.random.default_rng(np.random.SeedSequence(plan.seed))
    stop_reason = "finished"
    try:
        ledger.limit = plan.main_budget
        try:
            plan.opt.run(ledger, lo.size, rng, **plan.options)
        except _BudgetSpent:
            stop_reason = "budget"
        if plan.polish > 0.0 and ledger.n > 0:
            ledger.limit = plan.budget
            stop_reason = "finished"
            try:
                _polish(ledger, _best_u(ledger))
            except _BudgetSpent:
                stop_reason = "budget"
    finally:
        ledger.close()
    return _result(
        ledger,
        plan.opt,
        plan.names,
        plan.units,
        plan.budget,
        plan.seed,
        stop_reason,
        plan.options,
        plan.polish,
        plan.value_name,
        plan.value_units,
    )


class _Cancelled(Exception):
    """Raised inside an :class:`AskTell` search that is closed before it ends."""


class AskTell:
    """One search of :func:`search`, driven from outside: :meth:`ask` for the rows to
    simulate, :meth:`tell` their values.

    Every optimiser of :data:`OPTIMIZERS` gets this form, the scipy ones (which call
    their objective themselves) included: the optimiser runs in a thread of its own
    that stops at each objective call until the values are told. The optimiser's
    state, draws and decisions are those of :func:`search` with the same arguments, so
    the history is the same row for row whatever evaluates the rows, and with them
    (one call for the populations of many searches, :func:`run_together`).

    Parameters
    ----------
    bounds, method, budget, seed, names, units, limits, polish, options, value_name, value_units
        As for :func:`search` (and checked here, with its errors).

    Notes
    -----
    ``history["wall_s"]`` counts the search's own time: its optimiser's between a
    :meth:`tell` and the next :meth:`ask`, plus the ``cost_s`` told with each batch
    (its share of the simulator's time).
    """

    def __init__(
        self,
        bounds,
        *,
        method="cmaes",
        budget=300,
        seed=0,
        names=None,
        units=None,
        limits=None,
        polish=0.0,
        options=None,
        value_name="psi",
        value_units="deg",
    ):
        self.plan = _plan(
            bounds,
            method,
            budget,
            seed,
            names,
            units,
            limits,
            polish,
            options,
            value_name,
            value_units,
        )
        self._requests = queue.SimpleQueue()
        self._replies = queue.SimpleQueue()
        self._pending = None
        self._spent = 0.0
        self._resumed = time.perf_counter()
        self.result: SearchResult | None = None
        self._thread = threading.Thread(target=self._main, daemon=True)
        self._thread.start()

    def _clock(self):
        return self._spent + (time.perf_counter() - self._resumed)

    def _fun(self, x):
        self._spent += time.perf_counter() - self._resumed
        self._requests.put(("ask", x))
        kind, values, cost_s = self._replies.get()
        if kind == "stop":
            raise _Cancelled
        self._spent += cost_s
        self._resumed = time.perf_counter()
        return values

    def _main(self):
        try:
            res = _execute(self.plan, self._fun, clock=self._clock)
        except _Cancelled:
            self._requests.put(("cancelled", None))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller of ask()
            self._requests.put(("error", exc))
        else:
            self._requests.put(("done", res))

    def ask(self) -> np.ndarray | None:
        """The rows to evaluate next, ``(m, n_dim)`` in the units of ``bounds``; ``None``
        once the search has ended (its :class:`SearchResult` is then :attr:`result`).
        Asking again before :meth:`tell` returns the same rows."""
        if self.result is not None:
            return None
        if self._pending is None:
            kind, payload = self._requests.get()
            if kind == "error":
                raise payload
            if kind == "done":
                self.result = payload
                self._thread.join()
                return None
            self._pending = payload
        return self._pending

    def tell(self, values, cost_s: float = 0.0) -> None:
        """The values of the rows :meth:`ask` gave (``(m,)``, NaN for a failed run) and
        the seconds they cost this search."""
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask(); call ask() first")
        self._pending = None
        self._replies.put(("values", np.asarray(values), float(cost_s)))

    def close(self) -> None:
        """Stop the search if it is still running (its thread unwinds)."""
        if self.result is None and self._thread.is_alive():
            if self._pending is None:
                kind, payload = self._requests.get()
                if kind != "ask":
                    self._thread.join()
                    return
            self._pending = None
            self._replies.put(("stop", None, 0.0))
            self._thread.join()


def run_together(fun, searches, *, progress=False, desc="searches", chunk=None):
    """Run many :class:`AskTell` searches in lockstep: each round, the rows every
    running search asks for go to ``fun`` in one call, and each search is told its own.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> values`` over the rows of all the searches (they must share the
        parameters' meaning: one space).
    searches : sequence of AskTell
    progress : bool
        A bar over the sum of the budgets (its time-left estimate included).
    chunk : int, optional
        Most rows per call of ``fun`` (a larger round is split).

    Returns
    -------
    list of SearchResult
        In the order of ``searches``; each identical (``wall_s`` aside) to
        :func:`search` run alone with the same arguments, for a ``fun`` that evaluates
        each row on its own.
    """
    searches = list(searches)
    total = sum(s.plan.budget for s in searches)
    bar = tqdm(total=total, disable=not progress, desc=desc, unit="sim")
    try:
        running = list(searches)
        while running:
            asks = [(s, s.ask()) for s in running]
            for s, x in asks:
                if x is None:  # ended: what it did not spend counts as done
                    bar.update(s.plan.budget - s.result.n_simulations)
            asks = [(s, x) for s, x in asks if x is not None]
            running = [s for s, _ in asks]
            if not asks:
                break
            rows = np.concatenate([x for _, x in asks])
            t1 = time.perf_counter()
            if chunk is None or rows.shape[0] <= chunk:
                values = np.asarray(fun(rows), dtype=float)
            else:
                values = np.concatenate(
                    [
                        np.asarray(fun(rows[i : i + chunk]), dtype=float)
                        for i in range(0, rows.shape[0], chunk)
                    ]
                )
            cost = (time.perf_counter() - t1) / rows.shape[0]
            if values.shape != (rows.shape[0],):
                raise ValueError(
                    f"fun returned an array of shape {values.shape}; expected "
                    f"({rows.shape[0]},) for the rows of {len(asks)} searches"
                )
            k = 0
            for s, x in asks:
                m = x.shape[0]
                s.tell(values[k : k + m], cost_s=cost * m)
                k += m
            bar.update(rows.shape[0])  # the bar says the time left (aocs_lib.progress)
    finally:
        for s in searches:
            s.close()
        bar.close()
    return [s.result for s in searches]


def _best_u(ledger):
    values = np.concatenate(ledger.values)
    u = np.concatenate(ledger.rows_u)
    v = np.where(np.isfinite(values), values, -np.inf)
    return u[int(np.argmax(v))]


def _result(
    ledger, opt, names, units, budget, seed, stop_reason, options, polish, value_name, value_units
):
    n_dim = len(names)
    if ledger.n:
        u = np.concatenate(ledger.rows_u)
        values = np.concatenate(ledger.values)
        batch = np.concatenate(ledger.batches)
        wall = np.concatenate(ledger.walls)
    else:
        u, values = np.empty((0, n_dim)), np.empty(0)
        batch, wall = np.empty(0, dtype=int), np.empty(0)
    x = ledger.physical(u)
    finite = np.isfinite(values)
    best_so_far = np.maximum.accumulate(np.where(finite, values, -np.inf)) if ledger.n else values
    if finite.any():
        k = int(np.argmax(np.where(finite, values, -np.inf)))
        x_best, f_best = x[k].copy(), float(values[k])
    else:
        x_best, f_best = np.full(n_dim, np.nan), -np.inf
    sim = {"units": "1", "long_name": "simulation (in evaluation order)"}
    data = {
        name: ("simulation", x[:, k], {"units": unit, "long_name": f"{name} of the simulation"})
        for k, (name, unit) in enumerate(zip(names, units, strict=True))
    }
    data[value_name] = (
        "simulation",
        values,
        {"units": value_units, "long_name": f"{value_name} (NaN: failed run)"},
    )
    data["best_so_far"] = (
        "simulation",
        np.where(np.isfinite(best_so_far), best_so_far, np.nan),
        {"units": value_units, "long_name": f"largest finite {value_name} up to this simulation"},
    )
    data["batch"] = (
        "simulation",
        batch.astype(int),
        {"units": "1", "long_name": "objective call the simulation came in"},
    )
    data["stage"] = (
        "simulation",
        np.array(ledger.stages, dtype=object),
        {"units": "1", "long_name": "stage of the optimiser"},
    )
    data["wall_s"] = (
        "simulation",
        wall,
        {
            "units": "s",
            "long_name": "seconds the search had spent at the end of the simulation's batch",
        },
    )
    data["lower"] = (
        "parameter",
        ledger.lo.copy(),
        {"units": "per parameter", "long_name": "lower bound"},
    )
    data["upper"] = (
        "parameter",
        ledger.hi.copy(),
        {"units": "per parameter", "long_name": "upper bound"},
    )
    hist = xr.Dataset(
        data,
        coords={
            "simulation": ("simulation", np.arange(ledger.n), sim),
            "parameter": (
                "parameter",
                np.array(names, dtype=object),
                {"units": "1", "long_name": "parameter name"},
            ),
        },
        attrs={
            "title": f"worst-case search history ({opt.name})",
            "method": opt.name,
            "method_description": opt.description,
            "corner_starts": int(opt.corner_starts),
            "deterministic": int(opt.deterministic),
            "budget": int(budget),
            "seed": int(seed),
            "polish": float(polish),
            "options": repr(dict(options)),
            "stop_reason": stop_reason,
            "n_simulations": int(ledger.n),
            "n_nonfinite": int((~finite).sum()),
        },
    )
    return SearchResult(
        method=opt.name,
        x=x_best,
        fun=f_best,
        n_simulations=int(ledger.n),
        budget=int(budget),
        seed=int(seed),
        stop_reason=stop_reason,
        n_nonfinite=int((~finite).sum()),
        history=hist,
    )
