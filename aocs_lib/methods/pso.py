"""Particle-swarm optimisation with time-varying coefficients (P1 §6, eqs. 13-14).

The swarm searches a box of parameters for the minimum (or, with
:func:`maximize`, the maximum) of an objective that is evaluated for the whole
swarm at once: ``fun`` receives an ``(n_particles, n_dim)`` array and returns
``(n_particles,)`` values, so a batched simulator integrates one member per
particle in a single call.

Internally every parameter is scaled to ``[0, 1]`` so that the velocity clamp,
the convergence radius and the coefficients mean the same thing for every
parameter whatever its units.

References
----------
P1: Drobysheva & Tkachev (2025), eqs. (13)-(14) and the convergence condition
quoted from van den Bergh & Engelbrecht, Inf. Sci. 176 (2006) 937-971 (P1 ref.
[32]); time-varying acceleration coefficients after Ratnaweera, Halgamuge &
Watson, IEEE Trans. Evol. Comput. 8 (2004) 240-255; Kennedy & Eberhart (1995)
(P1 ref. [30]).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from aocs_lib.progress import tqdm

__all__ = [
    "MAX_ITER",
    "PATIENCE",
    "PSOResult",
    "RADIUS",
    "Schedule",
    "SwarmOptions",
    "TOL",
    "check_box",
    "maximize",
    "minimize",
    "swarm_size",
]

#: Largest velocity component, as a fraction of each parameter's range (the
#: swarm may cross at most half the box in one step).
VELOCITY_CLAMP = 0.5

# The swarm's defaults, declared once (every swarm of the workbench reads them):
#: iteration cap after the initial swarm (P1 table 5: 150)
MAX_ITER = 150
#: relative change of the best value below which an iteration counts as stalled (P1 §6)
TOL = 1e-4
#: consecutive stalled iterations needed to stop
PATIENCE = 10
#: convergence radius, max-norm in coordinates normalised to [0, 1]
RADIUS = 0.05


def swarm_size(n_dim: int, n_particles: int | Mapping | None = None) -> int:
    """Particles of a swarm over ``n_dim`` parameters: ``n_particles`` when given (an
    int, or a mapping of the dimension to the size), else ``10 + 2 n_dim`` (also for a
    dimension the mapping does not list)."""
    default = 10 + 2 * int(n_dim)
    if n_particles is None:
        return default
    if isinstance(n_particles, Mapping):
        return int(n_particles.get(int(n_dim), default))
    return int(n_particles)


@dataclass(frozen=True)
class Schedule:
    """Coefficients of the velocity update, linear in the iteration fraction.

    At iteration ``i = 1 .. max_iter`` the fraction is
    ``s = (i - 1) / (max_iter - 1)`` (``s = 0`` when ``max_iter == 1``) and each
    coefficient is ``c(s) = c_start + (c_end - c_start) s``.

    The default explores early and exploits late (time-varying acceleration
    coefficients, Ratnaweera et al. 2004, with a linearly decreasing inertia):
    ``c_in`` 0.9 -> 0.4, ``c_cog`` 2.0 -> 0.5, ``c_soc`` 0.5 -> 2.0. Because
    ``c_cog + c_soc = 2.5`` throughout, the convergence condition reads
    ``c_in > 0.25``, and ``c_in >= 0.4`` everywhere.

    Parameters
    ----------
    c_in_start, c_in_end : float
        Inertia coefficient ``c_in`` at the first and last iteration [-].
    c_cog_start, c_cog_end : float
        Cognitive coefficient ``c_cog`` (pull to the particle's own best) [-].
    c_soc_start, c_soc_end : float
        Social coefficient ``c_soc`` (pull to the swarm's best) [-].

    Raises
    ------
    ValueError
        If at some iteration ``c_in >= 1``, a coefficient is not finite,
        ``c_cog`` or ``c_soc`` is negative, or the convergence condition

        .. math:: c_{in} > \\tfrac{1}{2}(c_{soc} + c_{cog}) - 1

        (P1, from ref. [32]) fails. The coefficients are linear in ``s``, so
        the margin of each condition is linear too and checking the first and
        last iteration checks every iteration in between.

    Notes
    -----
    The condition is the deterministic one (random factors replaced by 1) of
    van den Bergh & Engelbrecht (2006), as P1 states it. With uniform random
    factors the second-order (variance) stability region of Poli (2009),
    ``c_cog + c_soc < 24 (1 - c_in^2) / (7 - 5 c_in)``, is narrower at large
    inertia; the default schedule lies outside it early (deliberately
    exploratory) and inside it once ``c_in`` falls below about 0.84.
    """

    c_in_start: float = 0.9
    c_in_end: float = 0.4
    c_cog_start: float = 2.0
    c_cog_end: float = 0.5
    c_soc_start: float = 0.5
    c_soc_end: float = 2.0

    def __post_init__(self):
        for name in (
            "c_in_start",
            "c_in_end",
            "c_cog_start",
            "c_cog_end",
            "c_soc_start",
            "c_soc_end",
        ):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"Schedule {name} = {value!r} is not finite")
        for where, s in (("first iteration (s = 0)", 0.0), ("last iteration (s = 1)", 1.0)):
            c_in, c_cog, c_soc = self.at(s)
            if c_in >= 1.0:
                raise ValueError(f"Schedule c_in = {c_in:g} at the {where}; expected c_in < 1")
            if c_cog < 0.0 or c_soc < 0.0:
                raise ValueError(
                    f"Schedule c_cog = {c_cog:g}, c_soc = {c_soc:g} at the {where}; "
                    "expected both >= 0"
                )
            bound = 0.5 * (c_soc + c_cog) - 1.0
            if not c_in > bound:
                raise ValueError(
                    f"Schedule violates the convergence condition c_in > (c_soc + c_cog)/2 - 1 "
                    f"at the {where}: c_in = {c_in:g}, c_cog = {c_cog:g}, c_soc = {c_soc:g}, "
                    f"(c_soc + c_cog)/2 - 1 = {bound:g}"
                )

    def at(self, s):
        """Coefficients ``(c_in, c_cog, c_soc)`` at iteration fraction ``s`` in [0, 1]."""
        return (
            self.c_in_start + (self.c_in_end - self.c_in_start) * s,
            self.c_cog_start + (self.c_cog_end - self.c_cog_start) * s,
            self.c_soc_start + (self.c_soc_end - self.c_soc_start) * s,
        )


@dataclass(frozen=True)
class SwarmOptions:
    """A swarm's stopping rule and coefficients (see :func:`minimize`), grouped so that a
    study passes them as one value."""

    tol: float = TOL
    patience: int = PATIENCE
    radius: float = RADIUS
    schedule: Schedule | None = None

    def as_kwargs(self) -> dict:
        """The keywords of :func:`minimize` / :func:`maximize`."""
        return {
            "tol": self.tol,
            "patience": self.patience,
            "radius": self.radius,
            "schedule": self.schedule,
        }


@dataclass(frozen=True)
class PSOResult:
    """Outcome of :func:`minimize` or :func:`maximize`.

    Attributes
    ----------
    x : (n_dim,) array
        Best position found, in the units of ``bounds``.
    fun : float
        Objective at ``x``, in the sign of the user's objective (so the
        maximum for :func:`maximize`); ``inf`` (``-inf`` for maximize) if no
        evaluation was finite.
    nit : int
        Iterations done after the initial swarm.
    n_simulations : int
        Objective evaluations (rows of ``fun``; simulations for a simulator),
        ``n_particles * (nit + 1)`` (the initial swarm included); ``fun`` was called
        ``nit + 1`` times. The name of
        :attr:`aocs_lib.methods.search.SearchResult.n_simulations`.
    stop_reason : {"converged", "max_iter"}
        Why the search stopped.
    n_nonfinite : int
        Evaluations that returned NaN or +-inf (treated as the worst value).
    history : xarray.Dataset
        Every iteration (0 = initial swarm): ``position`` (iteration,
        particle, parameter), ``value`` (iteration, particle; as returned by
        ``fun``, NaN kept), ``best_value`` (iteration), ``best_position``
        (iteration, parameter), ``c_in``, ``c_cog``, ``c_soc`` (iteration; NaN
        at iteration 0), ``lower``/``upper`` (parameter); settings and seed in
        ``attrs``.
    """

    x: np.ndarray
    fun: float
    nit: int
    n_simulations: int
    stop_reason: str
    n_nonfinite: int
    history: xr.Dataset = field(repr=False)


def minimize(
    fun: Callable[[np.ndarray], np.ndarray],
    bounds: Sequence[tuple[float, float]],
    *,
    n_particles: int = 24,
    max_iter: int = MAX_ITER,
    seed: int | None = 0,
    tol: float = TOL,
    patience: int = PATIENCE,
    radius: float = RADIUS,
    schedule: Schedule | None = None,
    names: Sequence[str] | None = None,
    progress: bool = False,
) -> PSOResult:
    """Minimise a batch objective over a box by particle-swarm optimisation.

    Each particle ``p`` moves by (P1 eqs. 13-14, with the usual uniform random
    factors that P1 omits in print)

    .. math::

        \\Delta x_p(i) = c_{in} \\Delta x_p(i-1)
            + c_{cog} r_1 [x_{p,best}(i) - x_p(i)]
            + c_{soc} r_2 [x_{best}(i) - x_p(i)],

        x_p(i+1) = x_p(i) + \\Delta x_p(i),

    with ``r1, r2 ~ U(0, 1)`` drawn independently per particle, dimension and
    iteration, ``x_{p,best}`` the particle's best position so far and
    ``x_best`` the swarm's. The coefficients follow ``schedule``, which
    satisfies ``c_in > (c_soc + c_cog)/2 - 1`` (P1 ref. [32]) and
    ``c_in < 1`` at every iteration.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> values`` with ``x`` an ``(n_particles, n_dim)`` array in the
        units of ``bounds`` and ``values`` of shape ``(n_particles,)``. Called
        once per iteration for the whole swarm (and once for the initial
        swarm). NaN and +-inf values are treated as the worst (+inf) and
        counted.
    bounds : sequence of (lo, hi)
        Box of the search, one pair per parameter, ``lo < hi``, finite.
    n_particles : int, optional
        Swarm size, at least 2. P1 uses 24.
    max_iter : int, optional
        Iteration cap after the initial swarm, at least 1. P1 uses 150 (6
        parameters) and 35 (7).
    seed : int or None, optional
        Seed of ``numpy.random.default_rng``; the same seed gives an identical
        result.
    tol : float, optional
        Relative change of the best value, ``|f_best(i-1) - f_best(i)| /
        |f_best(i)|`` (P1 §6), below which an iteration counts as stalled.
    patience : int, optional
        Consecutive stalled iterations needed to stop.
    radius : float, optional
        Convergence radius in normalised coordinates, max-norm: every particle
        must be within ``radius * (hi - lo)`` of the best position in every
        parameter.
    schedule : Schedule, optional
        Coefficient schedule; default :class:`Schedule()`.
    names : sequence of str, optional
        Parameter names for the ``parameter`` coordinate of the history;
        default ``"x0" .. "x{n_dim-1}"``.
    progress : bool, optional
        Show a ``tqdm`` progress bar.

    Returns
    -------
    PSOResult

    Raises
    ------
    TypeError
        If ``fun`` is not callable.
    ValueError
        On reversed, empty or non-finite bounds, ``n_particles < 2``,
        ``max_iter < 1``, bad ``tol``/``patience``/``radius``/``names``, or if
        ``fun`` returns an array of the wrong shape.

    Notes
    -----
    Search happens in ``u = (x - lo) / (hi - lo)`` in ``[0, 1]^n_dim``. Initial
    positions are uniform in the box and initial velocities are zero, so the
    first step is driven by the cognitive and social terms only (both zero for
    the swarm's best particle). Velocity components are clamped to
    ``+-VELOCITY_CLAMP`` (half the range). A particle that would leave the box
    is put on the wall and the velocity component normal to that wall is set
    to zero (an absorbing wall), so that the next step starts afresh from the
    cognitive and social pulls.

    The search stops (``stop_reason = "converged"``) at the first iteration at
    which the relative change of the best value has been below ``tol`` for
    ``patience`` consecutive iterations and every particle lies within
    ``radius`` (max-norm) of the best position; otherwise at ``max_iter``
    (``"max_iter"``). When the best value is 0 the relative change is 0 if
    the best did not change and infinite otherwise.

    References
    ----------
    P1 eqs. (13)-(14) and §6; van den Bergh & Engelbrecht (2006) (P1 ref. [32]).
    """
    return _swarm(
        fun,
        bounds,
        sign=1.0,
        n_particles=n_particles,
        max_iter=max_iter,
        seed=seed,
        tol=tol,
        patience=patience,
        radius=radius,
        schedule=schedule,
        names=names,
        progress=progress,
    )


def maximize(
    fun: Callable[[np.ndarray], np.ndarray],
    bounds: Sequence[tuple[float, float]],
    **kw,
) -> PSOResult:
    """Maximise a batch objective over a box (P1 §6: worst-case pointing error).

    Runs :func:`minimize` on ``-fun``. The result is reported in the sign of
    ``fun``: ``result.fun`` is the largest value found, and ``history``'s
    ``value`` and ``best_value`` are values of ``fun`` itself (``best_value``
    is then the running maximum). NaN and +-inf are treated as the worst
    value (the maximiser never prefers a point whose ``fun`` is ``+inf``).
    The relative-change stopping test is unaffected by the sign.

    Parameters
    ----------
    fun, bounds, **kw
        As for :func:`minimize`.

    Returns
    -------
    PSOResult
    """
    return _swarm(fun, bounds, sign=-1.0, **kw)


def check_box(bounds, names=None, limits: Mapping | None = None):
    """Validate a box: ``(n_dim, 2)`` array of finite ``lo < hi``, inside ``limits``.

    Parameters
    ----------
    bounds : sequence of (lo, hi)
        One pair per parameter.
    names : sequence of str, optional
        Parameter names for the messages; default ``x0 ..``.
    limits : mapping of name to (lo, hi), optional
        Allowed range of each named parameter (e.g. the parameter registry's box);
        a bound outside it raises.

    Returns
    -------
    (bounds array, names list)

    Raises
    ------
    ValueError
        Naming the parameter, its bounds and what is allowed.
    """
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bounds must be a sequence of (lo, hi) pairs, got {bounds!r}") from exc
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ValueError(
            f"bounds must be a sequence of (lo, hi) pairs, got an array of shape {b.shape}"
        )
    names = [f"x{k}" for k in range(b.shape[0])] if names is None else [str(n) for n in names]
    if len(names) != b.shape[0]:
        raise ValueError(f"names has {len(names)} entries; expected one per bound ({b.shape[0]})")
    if len(set(names)) != len(names):
        raise ValueError(f"names {names} are not unique")
    for name, (lo, hi) in zip(names, b, strict=True):
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ValueError(f"{name} bounds ({lo:g}, {hi:g}) are not finite")
        if lo > hi:
            raise ValueError(f"{name} bounds ({lo:g}, {hi:g}) are reversed; expected lo < hi")
        if lo == hi:
            raise ValueError(
                f"{name} bounds ({lo:g}, {hi:g}) are empty; expected lo < hi "
                "(fix a parameter inside fun instead)"
            )
        if limits is not None and name in limits:
            llo, lhi = (float(v) for v in limits[name])
            if lo < llo or hi > lhi:
                raise ValueError(
                    f"{name} bounds ({lo:g}, {hi:g}) lie outside its allowed range "
                    f"[{llo:g}, {lhi:g}]; expected bounds within it"
                )
    return b, names


def _check_inputs(fun, bounds, n_particles, max_iter, tol, patience, radius, names):
    if not callable(fun):
        raise TypeError(f"fun must be callable, got {type(fun).__name__}")
    b, names = check_box(bounds, names)
    if int(n_particles) != n_particles or n_particles < 2:
        raise ValueError(f"n_particles = {n_particles!r}; expected an integer >= 2")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter = {max_iter!r}; expected an integer >= 1")
    if not (np.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol = {tol!r}; expected a finite value >= 0")
    if int(patience) != patience or patience < 1:
        raise ValueError(f"patience = {patience!r}; expected an integer >= 1")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius = {radius!r}; expected a finite value > 0")
    return b, names


def _relative_change(previous, current):
    """P1 §6: |previous - current| / |current|, guarded for 0 and inf."""
    if not (np.isfinite(previous) and np.isfinite(current)):
        return 0.0 if previous == current and np.isfinite(current) else np.inf
    delta = abs(previous - current)
    if delta == 0.0:
        return 0.0
    return delta / abs(current) if current != 0.0 else np.inf


def _move(u, v, p_best, g_best, coefficients, rng):
    """One step of every particle in normalised coordinates: P1 eq. (14), then eq. (13),
    the velocity clamped to :data:`VELOCITY_CLAMP` and absorbing walls (a particle that
    leaves ``[0, 1]`` is put back on the wall with that velocity component zeroed)."""
    c_in, c_cog, c_soc = coefficients
    r1 = rng.random(u.shape)
    r2 = rng.random(u.shape)
    v = c_in * v + c_cog * r1 * (p_best - u) + c_soc * r2 * (g_best - u)
    np.clip(v, -VELOCITY_CLAMP, VELOCITY_CLAMP, out=v)
    u = u + v
    outside = (u < 0.0) | (u > 1.0)
    u = np.clip(u, 0.0, 1.0)
    v[outside] = 0.0
    return u, v


def _swarm(
    fun,
    bounds,
    *,
    sign,
    n_particles=24,
    max_iter=MAX_ITER,
    seed=0,
    tol=TOL,
    patience=PATIENCE,
    radius=RADIUS,
    schedule=None,
    names=None,
    progress=False,
):
    b, names = _check_inputs(fun, bounds, n_particles, max_iter, tol, patience, radius, names)
    n_particles, max_iter, patience = int(n_particles), int(max_iter), int(patience)
    schedule = Schedule() if schedule is None else schedule
    if not isinstance(schedule, Schedule):
        raise TypeError(f"schedule must be a Schedule, got {type(schedule).__name__}")
    n_dim = b.shape[0]
    lo, hi = b[:, 0], b[:, 1]
    span = hi - lo
    rng = np.random.default_rng(seed)

    def to_physical(u):
        # clip again: lo + 1 * (hi - lo) can round past hi
        return np.clip(lo + u * span, lo, hi)

    n_nonfinite = 0

    def evaluate(u):
        nonlocal n_nonfinite
        x = to_physical(u)
        raw = np.asarray(fun(x.copy()), dtype=float)
        if raw.shape != (n_particles,):
            raise ValueError(
                f"fun returned an array of shape {raw.shape}; expected ({n_particles},) "
                f"for a swarm of shape {x.shape}"
            )
        internal = sign * raw
        bad = ~np.isfinite(internal)
        n_nonfinite += int(bad.sum())
        internal = np.where(bad, np.inf, internal)
        return x, raw.copy(), internal

    # history buffers, trimmed at the end
    pos_hist = np.empty((max_iter + 1, n_particles, n_dim))
    val_hist = np.empty((max_iter + 1, n_particles))
    best_val_hist = np.empty(max_iter + 1)
    best_pos_hist = np.empty((max_iter + 1, n_dim))
    coef_hist = np.full((max_iter + 1, 3), np.nan)

    u = rng.random((n_particles, n_dim))
    v = np.zeros_like(u)
    x, raw, f = evaluate(u)
    p_best, p_val = u.copy(), f.copy()
    k = int(np.argmin(p_val))
    g_best, g_val = p_best[k].copy(), p_val[k]
    pos_hist[0], val_hist[0] = x, raw
    best_val_hist[0], best_pos_hist[0] = sign * g_val, to_physical(g_best)

    stalled = 0
    stop_reason = "max_iter"
    nit = 0
    bar = tqdm(total=max_iter, disable=not progress, desc="PSO", unit="it")
    try:
        for i in range(1, max_iter + 1):
            s = (i - 1) / (max_iter - 1) if max_iter > 1 else 0.0
            c_in, c_cog, c_soc = schedule.at(s)
            u, v = _move(u, v, p_best, g_best, (c_in, c_cog, c_soc), rng)
            x, raw, f = evaluate(u)
            improved = f < p_val
            p_best[improved], p_val[improved] = u[improved], f[improved]
            previous = g_val
            k = int(np.argmin(p_val))
            if p_val[k] < g_val:
                g_best, g_val = p_best[k].copy(), p_val[k]

            nit = i
            pos_hist[i], val_hist[i] = x, raw
            best_val_hist[i], best_pos_hist[i] = sign * g_val, to_physical(g_best)
            coef_hist[i] = c_in, c_cog, c_soc
            bar.update(1)
            if progress:
                bar.set_postfix(best=f"{sign * g_val:.6g}", refresh=False)

            stalled = stalled + 1 if _relative_change(previous, g_val) < tol else 0
            if stalled >= patience and np.max(np.abs(u - g_best)) <= radius:
                stop_reason = "converged"
                break
    finally:
        bar.close()

    n = nit + 1
    buffers = (pos_hist[:n], val_hist[:n], best_val_hist[:n], best_pos_hist[:n], coef_hist[:n])
    settings = {
        "objective": "maximize" if sign < 0 else "minimize",
        "seed": "None" if seed is None else str(seed),
        "n_particles": n_particles,
        "max_iter": max_iter,
        "tol": float(tol),
        "patience": patience,
        "radius": float(radius),
        "schedule": repr(schedule),
        "stop_reason": stop_reason,
        "nit": nit,
        "n_simulations": n_particles * n,
        "n_nonfinite": n_nonfinite,
    }
    history = _history(buffers, lo, hi, names, settings)
    return PSOResult(
        x=to_physical(g_best),
        fun=float(sign * g_val),
        nit=nit,
        n_simulations=n_particles * n,
        stop_reason=stop_reason,
        n_nonfinite=n_nonfinite,
        history=history,
    )


def _history(buffers, lo, hi, names, settings) -> xr.Dataset:
    """The swarm's history Dataset (see :class:`PSOResult`) from its trimmed buffers
    ``(position, value, best_value, best_position, coefficients)`` and its settings."""
    pos, val, best_val, best_pos, coef = buffers
    n, n_particles = val.shape
    return xr.Dataset(
        {
            "position": (
                ("iteration", "particle", "parameter"),
                pos,
                {"long_name": "particle position"},
            ),
            "value": (
                ("iteration", "particle"),
                val,
                {"long_name": "objective value as returned by fun (NaN kept)"},
            ),
            "best_value": (
                ("iteration",),
                best_val,
                {"long_name": "best objective value so far"},
            ),
            "best_position": (
                ("iteration", "parameter"),
                best_pos,
                {"long_name": "swarm best position so far"},
            ),
            "c_in": (("iteration",), coef[:, 0], {"long_name": "inertia coefficient"}),
            "c_cog": (("iteration",), coef[:, 1], {"long_name": "cognitive coefficient"}),
            "c_soc": (("iteration",), coef[:, 2], {"long_name": "social coefficient"}),
            "lower": (("parameter",), lo.copy(), {"long_name": "lower bound"}),
            "upper": (("parameter",), hi.copy(), {"long_name": "upper bound"}),
        },
        coords={
            "iteration": np.arange(n),
            "particle": np.arange(n_particles),
            "parameter": list(names),
        },
        attrs={
            "title": "particle-swarm optimisation history (P1 eqs. 13-14)",
            **{
                k: settings[k]
                for k in (
                    "objective",
                    "seed",
                    "n_particles",
                    "max_iter",
                    "tol",
                    "patience",
                    "radius",
                )
            },
            "radius_norm": "max-norm in coordinates normalised to [0, 1]",
            "velocity_clamp": VELOCITY_CLAMP,
            "wall": "absorbing: position clipped, velocity component zeroed",
            **{
                k: settings[k]
                for k in ("schedule", "stop_reason", "nit", "n_simulations", "n_nonfinite")
            },
        },
    )
