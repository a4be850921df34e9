"""Fitting Sun-vector models to one interval (docs/conventions.md §4 steps 5-6, P2 §1-2).

``J(b) = sum_i |S_meas(t_i) - S_mod(b, t_i)|^2`` (P2 eq. 1.1) is minimised by
``scipy.optimize.differential_evolution`` (F = 0.5, CR = 0.9, seeded, whole
population per call) and polished by ``scipy.optimize.least_squares`` (TRF,
inside the same bounds).

Uncertainty
-----------
* ``sigma_J = sqrt(J / (3N - 5))`` and ``delta_S = arccos(1 - sigma_J^2 / 2)``
  exactly as P2 defines them (eq. 1.4; for p != 5 parameters ``3N - p``).
  Note that ``delta_S`` is the angle whose *chord* is the RMS residual per
  *component*; the RMS angle between measured and modelled vectors is about
  ``sqrt(3/2) * sqrt(2)`` times larger for small errors, so it is reported
  beside it (``rms_angle``).
* Parameter errors: Gauss-Newton covariance ``s^2 (G^T G)^-1``, G the residual
  Jacobian (central differences).  P2 eq. (1.3), ``sigma_J^2 (dJ/db_i)^-1``, is
  undefined at the optimum, where the gradient vanishes, so it is not used.
  The residual of two unit vectors has only two degrees of freedom (the radial
  component is second order), so ``s^2 = J / (2N - p)``; with P2's ``3N - 5``
  the errors would come out ``sqrt(3/2)`` too small (a Monte Carlo test pins this).

One interval
------------
:func:`fit_interval` fits one model to one interval and returns an
:class:`IntervalFit`: the constant-omega model in the **Sun gauge** first (every
observable attitude representable; the reference for the checks below and the
start of the Euler fit), then

* ``model="constant_omega"``: P2's fit itself, ``b = (omega, psi, alpha)`` with
  ``phi(t0) = 0`` inside P2 table 2's bounds.  If its J exceeds the Sun-gauge J
  by more than the chi-square(2) 99.9 % point (:data:`CHI2_2_999`, in units of
  ``s^2``), no ``phi = 0`` solution with alpha in [0, 90 deg] represents the
  data: ``alpha_range_ok`` is False and the P2-form numbers are not a fit;
* ``model="euler"``: the torque-free Euler model with inertia ratios, DE inside
  :func:`euler_bounds` around the Sun-gauge solution, then polished; its
  ``S_B(t0)`` is encoded in P2's form by :func:`p2_form_angles`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from aocs_lib.profiles import NAMES as PROFILE_NAMES
from aocs_lib.profiles import Profile, ReconstructSizes, profile
from aocs_lib.telemetry.models import (
    attitude_p2,
    attitude_sun_gauge,
    constant_omega_attitude,
    constant_omega_sun,
    euler_attitude,
    euler_sun,
    inertia_from_ratios,
    p2_reachable,
    sun_frame,
)

__all__ = [
    "CHI2_2_999",
    "MODELS",
    "Problem",
    "FitResult",
    "IntervalFit",
    "problem",
    "residuals",
    "fit",
    "fit_interval",
    "euler_bounds",
    "gauss_newton_covariance",
    "sigma_J",
    "delta_S",
    "sun_body_t0",
    "p2_form_angles",
    "attitude_series",
    "reconstruct_sizes",
    "DEFAULT_BOUNDS",
    "SUN_GAUGE_BOUNDS",
    "DE_MUTATION",
    "DE_RECOMBINATION",
]

#: chi-square with 2 degrees of freedom, 99.9 % point
CHI2_2_999 = 13.8155

#: the rotation models :func:`fit_interval` fits
MODELS = ("constant_omega", "euler")

#: the default search box of a fit (deg/s, deg): body rates within +-3 deg/s, the attitude
#: angles over their whole range; P2 chose the same box (its table 2, which
#: tests/test_telemetry_p2.py holds these to); pass ``bounds`` to :func:`problem` for
#: another box
DEFAULT_BOUNDS = {
    "omega_x": (-3.0, 3.0),
    "omega_y": (-3.0, 3.0),
    "omega_z": (-3.0, 3.0),
    "psi": (0.0, 360.0),
    "alpha": (0.0, 90.0),
}

#: the Sun gauge (constant omega, every observable attitude): the default rates, beta and lam
SUN_GAUGE_BOUNDS = {**DEFAULT_BOUNDS, "beta": (0.0, 180.0), "lam": (0.0, 360.0)}

#: differential evolution of every fit: F (mutation) and CR (recombination), P2 §2
DE_MUTATION = 0.5
DE_RECOMBINATION = 0.9

UNITS = {
    "omega_x": "deg/s",
    "omega_y": "deg/s",
    "omega_z": "deg/s",
    "psi": "deg",
    "alpha": "deg",
    "beta": "deg",
    "lam": "deg",
    "mu": "1",
    "kappa": "1",
}


@dataclass(frozen=True)
class Problem:
    """A model, its parameter vector and bounds, for one interval's data.

    ``kind``: ``"p2"`` (constant omega, P2's phi = 0 angles), ``"free"``
    (constant omega, Sun gauge: every observable attitude), ``"euler"``
    (torque-free, Sun gauge, inertia ratios mu and kappa = Iz/Ix).
    """

    kind: str
    names: tuple
    bounds: tuple
    t: np.ndarray  # (N,) s since t0
    sun_I: np.ndarray  # (N, 3)
    sun_meas: np.ndarray  # (N, 3) unit
    A_O2I0: np.ndarray  # (3, 3) at t0
    A_SI0: np.ndarray  # (3, 3) Sun frame at t0
    step_s: float = 10.0

    @property
    def n(self):
        return len(self.t)


def problem(kind, data, bounds=None, step_s=10.0):
    """Build a :class:`Problem` from an interval's data (``intervals.IntervalData``).

    Default bounds: :data:`DEFAULT_BOUNDS` for ``p2`` (P2 table 2's box); for ``free`` the
    same rates with beta in [0, 180], lam in [0, 360]; ``euler`` needs explicit bounds.
    """
    names = {
        "p2": ("omega_x", "omega_y", "omega_z", "psi", "alpha"),
        "free": ("omega_x", "omega_y", "omega_z", "beta", "lam"),
        "euler": ("omega_x", "omega_y", "omega_z", "beta", "lam", "mu", "kappa"),
    }[kind]
    if bounds is None:
        if kind == "euler":
            raise ValueError("the euler problem needs bounds (see fit.euler_bounds)")
        bounds = tuple(SUN_GAUGE_BOUNDS[k] for k in names)
    bounds = tuple(tuple(map(float, b)) for b in bounds)
    for name, (lo, hi) in zip(names, bounds, strict=True):
        if lo > hi:
            raise ValueError(f"{name} bounds ({lo}, {hi}) are reversed; expected lo <= hi")
    A_O2I0 = data.A_O2I[0]
    A_SI0 = sun_frame(data.sun_I[0], A_O2I0[2])
    return Problem(kind, names, bounds, data.t, data.sun_I, data.sun_meas, A_O2I0, A_SI0, step_s)


def initial_attitude(prob, x):
    """``A_BI(t0)`` (P, 3, 3) for parameter rows x (P, D)."""
    x = np.atleast_2d(x)
    a, b = np.radians(x[:, 3]), np.radians(x[:, 4])
    if prob.kind == "p2":
        return attitude_p2(a, b, prob.A_O2I0)
    return attitude_sun_gauge(a, b, prob.A_SI0)


def predict(prob, x, t=None, sun_I=None):
    """Modelled Sun vectors (P, N, 3) for parameter rows x (P, D)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    t = prob.t if t is None else t
    sun_I = prob.sun_I if sun_I is None else sun_I
    omega = np.radians(x[:, :3])
    A0 = initial_attitude(prob, x)
    if prob.kind == "euler":
        inertia = inertia_from_ratios(x[:, 5], x[:, 6])
        return euler_sun(omega, inertia, A0, sun_I, t, prob.step_s)
    return constant_omega_sun(omega, A0, sun_I, t)


def residuals(prob, x):
    """``S_meas - S_mod`` flattened, (P, 3N)."""
    S = predict(prob, x)
    return (prob.sun_meas[None] - S).reshape(S.shape[0], -1)


def sigma_J(J, n_vectors, n_params=5):
    """P2's ``sigma_J = sqrt(J / (3N - p))`` (P2 text under eq. 1.3)."""
    return np.sqrt(J / (3 * n_vectors - n_params))


def delta_S(sig):
    """P2 eq. (1.4): ``delta_S = arccos(1 - sigma_J^2 / 2)`` [deg]."""
    return np.degrees(np.arccos(np.clip(1.0 - 0.5 * np.asarray(sig) ** 2, -1.0, 1.0)))


def _fd_jacobian(prob, x, rel=1e-6):
    """Central-difference Jacobian (3N, D) with all 2D perturbations in one model call."""
    x = np.asarray(x, dtype=float)
    d = len(x)
    scale = np.array([1e-4 if UNITS[k] == "deg/s" else 1e-3 for k in prob.names])
    h = np.maximum(scale, rel * np.abs(x))
    X = np.repeat(x[None], 2 * d, axis=0)
    X[np.arange(d), np.arange(d)] += h
    X[d + np.arange(d), np.arange(d)] -= h
    R = residuals(prob, X)
    return (R[:d] - R[d:]).T / (2 * h)


def gauss_newton_covariance(G, J, n_vectors):
    """``s^2 (G^T G)^-1`` with ``s^2 = J / (2N - p)`` (two d.o.f. per unit vector).

    Parameters
    ----------
    G : (3N, p) array
        Jacobian of the residuals ``S_meas - S_mod`` (sign irrelevant).
    J : float
        Cost at the optimum.
    n_vectors : int
    """
    p = G.shape[1]
    s2 = J / (2 * n_vectors - p)
    return s2 * np.linalg.pinv(G.T @ G)


@dataclass
class FitResult:
    kind: str
    names: tuple
    x: np.ndarray
    J: float
    n: int
    cov: np.ndarray
    de_wall_s: float
    de_nfev: int
    polish_wall_s: float
    x_de: np.ndarray
    J_de: float
    bounds: tuple
    extra: dict = field(default_factory=dict)

    @property
    def sigma(self):
        return np.sqrt(np.clip(np.diag(self.cov), 0, None))

    @property
    def sigma_J(self):
        return float(sigma_J(self.J, self.n, len(self.x)))

    @property
    def delta_S(self):
        return float(delta_S(self.sigma_J))

    def at_bound(self, tol=0.05):
        """Parameter names within ``tol`` of a bound (periodic angles excluded)."""
        out = []
        for name, v, (lo, hi) in zip(self.names, self.x, self.bounds, strict=True):
            if name in ("psi", "lam"):
                continue
            if min(v - lo, hi - v) <= tol * (1.0 if UNITS[name] == "deg" else 0.01):
                out.append(name)
        return out

    def as_dict(self):
        return {n: float(v) for n, v in zip(self.names, self.x, strict=True)}


def _wrap(prob, x):
    """Bring periodic angles into their bounds (DE and TRF may sit on the seam)."""
    x = np.array(x, dtype=float)
    for i, name in enumerate(prob.names):
        if name in ("psi", "lam"):
            lo, hi = prob.bounds[i]
            if hi - lo >= 360.0 - 1e-9:
                x[i] = lo + np.mod(x[i] - lo, 360.0)
    return x


def fit(
    prob,
    seed=0,
    popsize=15,
    maxiter=300,
    tol=1e-7,
    x0=None,
    polish=True,
    init="latinhypercube",
    n_starts=3,
    extra_starts=(),
):
    """Minimise J over the bounds by differential evolution, then polish.

    Parameters
    ----------
    prob : Problem
    seed : int
        DE seed (``rng``).
    popsize, maxiter, tol : DE settings (F = 0.5, CR = 0.9 as P2 table 2 / Storn & Price).
    x0 : (D,) array, optional
        A member of the initial population (e.g. a simpler model's solution).
    n_starts : int
        Independent DE runs (seeds spawned from ``seed``); the best is kept.  J is
        sharply multimodal in the rates (0.01 deg/s over 6400 s is 64 deg of
        phase), and one DE run converges early into a wrong-rate basin in about
        one seed of three; three runs cost less than one run with a 3x population.
    extra_starts : sequence of (D,) arrays
        Further points polished beside each DE run's best (e.g. a gyro reading).
    polish : bool
        Local least-squares polish inside the bounds.

    Returns
    -------
    FitResult
    """
    lo = np.array([b[0] for b in prob.bounds])
    hi = np.array([b[1] for b in prob.bounds])

    def cost(X):  # X: (D, S) as scipy's vectorized DE passes it
        R = residuals(prob, X.T)
        return np.sum(R**2, axis=1)

    t_start = time.perf_counter()
    de, nfev, candidates = None, 0, []
    for child in np.random.SeedSequence(seed).spawn(n_starts):
        run = differential_evolution(
            cost,
            list(zip(lo, hi, strict=True)),
            mutation=DE_MUTATION,
            recombination=DE_RECOMBINATION,
            popsize=popsize,
            maxiter=maxiter,
            tol=tol,
            rng=np.random.default_rng(child),
            polish=False,
            init=init,
            x0=None if x0 is None else np.clip(x0, lo, hi),
            vectorized=True,
            updating="deferred",
        )
        nfev += int(run.nfev)
        candidates.append((float(run.fun), run.x))
        if de is None or run.fun < de.fun:
            de = run
    de_wall = time.perf_counter() - t_start
    t_start = time.perf_counter()
    candidates += [
        (float(cost(np.clip(z, lo, hi)[:, None])[0]), np.clip(z, lo, hi)) for z in extra_starts
    ]
    best_J, x = min(candidates, key=lambda c: c[0])
    if polish:
        scale = np.array([0.01 if UNITS[k] == "deg/s" else 1.0 for k in prob.names])
        scale[[i for i, k in enumerate(prob.names) if k in ("mu", "kappa")]] = 0.01
        for _, z in candidates:
            ls = least_squares(
                lambda zz: residuals(prob, zz)[0],
                z,
                jac=lambda zz: _fd_jacobian(prob, zz),
                bounds=(lo, hi),
                method="trf",
                x_scale=scale,
                xtol=1e-10,
                ftol=1e-12,
                gtol=1e-10,
                max_nfev=200,
            )
            if 2 * ls.cost < best_J:
                best_J, x = 2 * ls.cost, ls.x
    x = _wrap(prob, x)
    J = float(np.sum(residuals(prob, x) ** 2))
    G = _fd_jacobian(prob, x)
    cov = gauss_newton_covariance(G, J, prob.n)
    return FitResult(
        prob.kind,
        prob.names,
        x,
        J,
        prob.n,
        cov,
        de_wall,
        nfev,
        time.perf_counter() - t_start,
        np.asarray(de.x),
        float(de.fun),
        prob.bounds,
    )


def rms_angle_deg(prob, x):
    """RMS angle between measured and modelled Sun vectors [deg]."""
    S = predict(prob, x)[0]
    c = np.clip(np.sum(S * prob.sun_meas, axis=1) / np.linalg.norm(S, axis=1), -1, 1)
    return float(np.degrees(np.sqrt(np.mean(np.arccos(c) ** 2))))


# --------------------------------------------------------------------------------------
# one interval


def reconstruct_sizes(sizes):
    """The DE sizes and Monte Carlo draws of a reconstruction.

    Parameters
    ----------
    sizes : str, Profile or ReconstructSizes
        A profile name (:data:`aocs_lib.profiles.NAMES`), whose ``.reconstruct`` is
        taken, or the sizes themselves.

    Raises
    ------
    ValueError
        For an unknown profile name (naming the allowed ones) or another type.
    """
    if isinstance(sizes, ReconstructSizes):
        return sizes
    if isinstance(sizes, (str, Profile)):
        return profile(sizes).reconstruct
    raise ValueError(
        f"profile = {sizes!r}; expected one of {PROFILE_NAMES} or an "
        "aocs_lib.profiles.ReconstructSizes"
    )


def euler_bounds(x_free, omega_halfwidth=0.6):
    """Euler-fit bounds around a Sun-gauge constant-omega solution ``x_free``.

    Rates: +-``omega_halfwidth`` deg/s transverse (nutation), +-0.1 deg/s about Y;
    beta +-15 deg, lam +-30 deg; mu in [0.02, 0.8]; kappa = Iz/Ix in [0.8, 1.25].
    """
    x = np.asarray(x_free, float)
    return [
        (x[0] - omega_halfwidth, x[0] + omega_halfwidth),
        (x[1] - 0.1, x[1] + 0.1),
        (x[2] - omega_halfwidth, x[2] + omega_halfwidth),
        (max(0.0, x[3] - 15.0), min(180.0, x[3] + 15.0)),
        (x[4] - 30.0, x[4] + 30.0),
        (0.02, 0.8),
        (0.8, 1.25),
    ]


def sun_body_t0(prob, x):
    """Modelled Sun direction in body axes at t0, (3,), for parameters ``x`` (observable)."""
    return predict(prob, x, t=np.zeros(1), sun_I=prob.sun_I[:1])[0, 0]


def attitude_series(prob, x, t):
    """``A_BI`` (N, 3, 3) of a fitted model at times ``t`` [s] since t0."""
    X = np.atleast_2d(x)
    A0 = initial_attitude(prob, X)
    if prob.kind == "euler":
        A, _ = euler_attitude(
            np.radians(X[:, :3]), inertia_from_ratios(X[:, 5], X[:, 6]), A0, t, prob.step_s
        )
        return A[0]
    return constant_omega_attitude(np.radians(X[:, :3]), A0, t)[0]


def p2_form_angles(prob, x, cov, n_mc=200, seed=0):
    """P2's ``phi(t0) = 0`` encoding ``(psi, alpha)`` of a fit's ``S_B(t0)``.

    Of the (up to) two solutions of :func:`~aocs_lib.telemetry.models.p2_reachable`
    the one with alpha in [0, 90 deg] is taken, else the one nearest 45 deg; the
    sigmas are the spread over ``n_mc`` draws of the parameters from N(x, cov).

    Returns
    -------
    ok : bool
        A solution with alpha in [0, 90 deg] exists.
    psi, alpha, psi_sigma, alpha_sigma : float [deg]
        NaN where no solution exists (or fewer than two draws have one).
    """
    rng = np.random.default_rng(seed)
    sun_O2 = prob.A_O2I0 @ prob.sun_I[0]

    def enc(xx):
        ok, sols = p2_reachable(sun_O2, sun_body_t0(prob, xx))
        if not sols:
            return False, np.nan, np.nan
        inside = [s for s in sols if 0 <= s[1] <= np.pi / 2]
        psi, alpha = (inside or sorted(sols, key=lambda s: abs(s[1] - np.pi / 4)))[0]
        return ok, np.degrees(psi), np.degrees(alpha)

    ok, psi, alpha = enc(x)
    draws = rng.multivariate_normal(x, cov, size=n_mc, method="eigh") if n_mc else []
    vals = np.array([enc(d)[1:] for d in draws]) if len(draws) else np.empty((0, 2))
    dpsi = np.degrees(np.angle(np.exp(1j * np.radians(vals[:, 0] - psi)))) if len(vals) else []
    finite = np.isfinite(vals[:, 1]) if len(vals) else np.zeros(0, bool)
    s_psi = float(np.std(np.asarray(dpsi)[finite])) if finite.sum() > 1 else np.nan
    s_alpha = float(np.std(vals[finite, 1])) if finite.sum() > 1 else np.nan
    return bool(ok), psi, alpha, s_psi, s_alpha


@dataclass(frozen=True, repr=False)
class IntervalFit:
    """One interval fitted with one model: what :func:`fit_interval` returns.

    Attributes
    ----------
    data : IntervalData
        The interval's Sun vectors with the orbit and Sun at their times.
    model : {"constant_omega", "euler"}
    problem : Problem
        The model fitted: kind ``"p2"`` (P2's phi(t0) = 0 angles) for
        ``constant_omega``, ``"euler"`` for ``euler``.
    result : FitResult
        Its optimum ``result.x`` (omega [deg/s], angles [deg], mu, kappa [1]),
        Gauss-Newton covariance, J, sigma_J, delta_S [deg], DE statistics.
    sun_gauge : FitResult
        The constant-omega fit in the Sun gauge (kind ``"free"``: every observable
        attitude); reference of ``delta_J_sigma2``, start of the Euler fit.
    psi_deg, alpha_deg : float
        P2's 2-3-2 angles psi(t0), alpha(t0) with phi(t0) = 0 [deg]: fitted
        (constant_omega) or the encoding of the fitted S_B(t0) (euler).
    psi_sigma_deg, alpha_sigma_deg : float
        Their 1-sigma [deg]: Gauss-Newton (constant_omega), Monte Carlo (euler).
    alpha_range_ok : bool
        A phi(t0) = 0 solution with alpha in [0, 90 deg] represents the data.
    delta_J_sigma2 : float
        ``(J_P2 - J_sun_gauge) / s^2``, ``s^2 = J_sun_gauge / (2N - 5)``; above
        :data:`CHI2_2_999` no P2-form solution fits (NaN for euler).
    """

    data: object
    model: str
    problem: Problem
    result: FitResult
    sun_gauge: FitResult
    psi_deg: float
    alpha_deg: float
    psi_sigma_deg: float
    alpha_sigma_deg: float
    alpha_range_ok: bool
    delta_J_sigma2: float

    def __repr__(self):
        r = self.result
        extra = f", mu={r.x[5]:.4f}+-{r.sigma[5]:.4f}" if self.model == "euler" else ""
        return (
            f"IntervalFit(model={self.model!r}, interval={self.data.index + 1}, "
            f"t0={self.data.t0.isoformat()}, n={self.data.n}, "
            f"omega={np.round(r.x[:3], 4).tolist()} deg/s, delta_S={r.delta_S:.3f} deg, "
            f"psi={self.psi_deg:.1f} deg, alpha={self.alpha_deg:.1f} deg, "
            f"alpha_range_ok={self.alpha_range_ok}{extra})"
        )

    @property
    def sun_model(self):
        """Modelled Sun vectors in body axes at the measurement times, (N, 3)."""
        return predict(self.problem, self.result.x)[0]

    @property
    def sun_body_t0(self):
        """Fitted Sun direction in body axes at t0, (3,)."""
        return sun_body_t0(self.problem, self.result.x)

    @property
    def rms_angle_deg(self):
        """RMS angle between measured and modelled Sun vectors [deg]."""
        return rms_angle_deg(self.problem, self.result.x)


def _gyro_at_t0(data, max_dt_s=60.0):
    """Fine-gyro rate [deg/s] of the beacon nearest t0, if within ``max_dt_s``."""
    tel = data.telemetry
    if "fine_gyro" not in tel or tel.sizes["time"] == 0:
        return None
    dt = np.abs(
        (tel["time"].values - np.datetime64(data.t0.replace(tzinfo=None), "ns"))
        / np.timedelta64(1, "s")
    )
    i = int(np.argmin(dt))
    g = tel["fine_gyro"].values[i]
    if dt[i] > max_dt_s or not np.all(np.isfinite(g)) or np.linalg.norm(g) > 10:
        return None
    return g


def fit_interval(data, model="constant_omega", *, seed=0, sizes="paper"):
    """Fit one rotation model to one interval's Sun vectors (docs/conventions.md §4 steps 4-6).

    Parameters
    ----------
    data : IntervalData
        From :func:`aocs_lib.telemetry.intervals.interval_data`.
    model : {"constant_omega", "euler"}
        P2's constant body rate, or the torque-free Euler model with inertia
        ratios ``mu = (Iy - Iz)/Ix`` and ``kappa = Iz/Ix``.
    seed : int
        Seed of every DE run and Monte Carlo draw.
    sizes : str, Profile or ReconstructSizes
        DE sizes per model and Monte Carlo draws (:func:`reconstruct_sizes`).

    Returns
    -------
    IntervalFit
    """
    if model not in MODELS:
        raise ValueError(f"model {model!r} unknown; expected one of {MODELS}")
    sizes = reconstruct_sizes(sizes)
    free = fit(problem("free", data), seed=seed, **sizes.constant.as_dict())
    if model == "constant_omega":
        prob = problem("p2", data)
        res = fit(prob, seed=seed, **sizes.constant.as_dict())
        s2 = free.J / (2 * data.n - 5)
        delta_J = (res.J - free.J) / s2
        ok = bool(delta_J < CHI2_2_999)
        angles = (float(res.x[3]), float(res.x[4]), float(res.sigma[3]), float(res.sigma[4]))
    else:
        prob = problem("euler", data, bounds=euler_bounds(free.x))
        x0 = np.r_[free.x, 0.3, 1.0]
        extra = [x0]
        g = _gyro_at_t0(data)
        if g is not None:  # P2 §2: rate ranges "from the gyro telemetry"; here only a start
            extra.append(np.r_[g, free.x[3:], 0.3, 1.0])
        res = fit(prob, seed=seed, x0=x0, extra_starts=extra, **sizes.euler.as_dict())
        ok, *angles = p2_form_angles(prob, res.x, res.cov, sizes.n_mc, seed)
        delta_J = np.nan
    psi, alpha, s_psi, s_alpha = angles
    return IntervalFit(data, model, prob, res, free, psi, alpha, s_psi, s_alpha, ok, delta_J)
