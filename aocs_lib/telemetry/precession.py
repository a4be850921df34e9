"""Regular-precession analysis (P2 §2, table 4; docs/conventions.md §4 step 7).

P2 takes the cone swept by the body Y axis: its axis K (taken as the angular
momentum direction), half-angle ``alpha_k``, the precession rate, the angle
``epsilon`` between K and the Sun, and the inertia ratio

    mu = 1 - (omega_n / omega_y) ctg(alpha_k),   omega_n = sqrt(omega_x^2 + omega_z^2)

(the ratio ``phi'/omega_y`` of the relative spin to the body rate, P2 ref. [19]).
For an axisymmetric body (Ix = Iz) regular precession gives
``tan(alpha_k) = Ix omega_n / (Iy omega_y)``, hence
``(omega_n/omega_y) ctg(alpha_k) - 1 = (Iy - Iz)/Ix``: P2's printed expression
is ``phi'/omega_y = -mu`` and equals mu in magnitude; both are reported
(``mu_p2_formula`` as printed, ``mu_precession`` with the physical sign).

Two consequences the tables make visible:

* Under the constant-omega model the body turns rigidly about omega, so in
  inertial axes Y sweeps a cone about omega with ``ctg(alpha_k) = omega_y/omega_n``
  and P2's formula returns exactly 0.  P2's non-zero values can only come from
  the cone of the Y hodograph in the rotating orbital frame O2 (P2 fig. 11),
  but there O2's own rotation (0.06 deg/s, ~400 deg per interval) dominates the
  hodograph: cones fitted over windows of two spin periods (``*_O2_windows``)
  are reported as a diagnostic only.  :func:`precession_constant_omega`
  therefore reports the inertial cone (K = omega direction), for which P2's
  formula gives 0 identically: under P2's own model mu is not observable, and
  the Euler model is what estimates it.
* Under the torque-free Euler model K is the angular momentum exactly,
  ``alpha_k`` the mean nutation angle and mu a fitted parameter.

Two precession rates
--------------------
* **Ours** (``precession_rate_deg_s``): the inertial rate of body Y about K.
  Euler model: the interval mean of the rate of the precession angle about H,
  ``psi' = |H| (Ix wx^2 + Iz wz^2)/(Ix^2 wx^2 + Iz^2 wz^2)``; for an
  axisymmetric body (Ix = Iz) regular precession gives
  :func:`precession_rate_regular`, ``psi' = |K|/Ix = sqrt(omega_n^2 + ((1 + mu) omega_y)^2)``,
  about (1 + mu) times the body rate.  Constant-omega model: the slope of Y's
  azimuth about its inertial cone axis, which is ``|omega|`` exactly.
* **P2's** (``precession_rate_p2_definition_deg_s``,
  :func:`precession_rate_p2_definition`): ``|omega|``, the rate at which body Y
  turns about its cone axis under P2's constant-omega model (a rigid rotation
  about omega).  For the Euler model the interval mean of ``|omega(t)|``.  It
  reproduces P2's table-4 rates from P2's table-3 ``|omega|`` to 0.01 deg/s in four
  of the five intervals; P2's own scheme (fig. 12, ``omega = psi' K + phi' Y``)
  would give ``psi' = omega_n / sin(alpha_k)`` instead (see ``docs/bugsat1.md``).
  It is the body rate, not the rate of Y about K once the body spins relative to
  its precession (mu != 0).

:func:`precession` does it for one :class:`~aocs_lib.telemetry.fit.IntervalFit`
and returns a :class:`Precession`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aocs_lib.telemetry.geometry import Geometry
from aocs_lib.telemetry.intervals import dense_geometry
from aocs_lib.telemetry.models import constant_omega_attitude, euler_motion, inertia_from_ratios

__all__ = [
    "Estimate",
    "Precession",
    "precession",
    "cone_fit",
    "windowed_cone",
    "mu_p2_formula",
    "mu_precession",
    "precession_rate_p2_definition",
    "precession_rate_regular",
    "precession_constant_omega",
    "precession_euler",
]


def cone_fit(y, t):
    """Cone axis, half-angle and rate of unit vectors ``y`` (N, 3) at times ``t`` (N,) [s].

    The points of a circular cone lie on a plane with normal K: K is the
    eigenvector of the smallest eigenvalue of their scatter matrix, signed so
    that ``K . mean(y) > 0``; ``alpha_k = arccos(mean(y . K))``; the rate is the
    least-squares slope of the unwrapped azimuth of y about K [rad/s]
    (positive anticlockwise about K).
    """
    y = np.asarray(y, float)
    c = y - y.mean(axis=0)
    w, v = np.linalg.eigh(c.T @ c)
    K = v[:, 0]
    if K @ y.mean(axis=0) < 0:
        K = -K
    alpha_k = float(np.arccos(np.clip(np.mean(y @ K), -1, 1)))
    e1 = np.cross(K, [1.0, 0, 0] if abs(K[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(K, e1)
    az = np.unwrap(np.arctan2(y @ e2, y @ e1))
    rate = float(np.polyfit(t, az, 1)[0])
    return K, alpha_k, rate


def windowed_cone(y, t, window_s):
    """Mean half-angle and rate of cones fitted in sliding windows of ``window_s``.

    In a rotating frame (O2 turns at the orbital rate, ~0.06 deg/s) the Y axis
    does not sweep one cone over an interval; over a few spin periods it does.
    """
    t = np.asarray(t, float)
    starts = np.arange(t[0], t[-1] - window_s + 1e-9, window_s / 2)
    if len(starts) == 0:
        starts = np.array([t[0]])
    a, r = [], []
    for t1 in starts:
        m = (t >= t1) & (t <= t1 + window_s)
        if m.sum() < 8:
            continue
        _, ak, rate = cone_fit(y[m], t[m])
        a.append(ak)
        r.append(rate)
    return float(np.mean(a)), float(np.mean(np.abs(r)))


def mu_p2_formula(omega_n, omega_y, alpha_k):
    """P2's printed ``mu = 1 - (omega_n/omega_y) ctg(alpha_k)`` (= phi'/omega_y)."""
    return 1.0 - (omega_n / omega_y) / np.tan(alpha_k)


def mu_precession(omega_n, omega_y, alpha_k):
    """``(Iy - Iz)/Ix = (omega_n/omega_y) ctg(alpha_k) - 1`` for regular precession (Ix = Iz)."""
    return (omega_n / omega_y) / np.tan(alpha_k) - 1.0


def precession_rate_p2_definition(omega):
    """P2's precession rate: ``|omega|`` of body rates ``omega`` (..., 3), in their units.

    Under P2's constant-omega model the body turns rigidly about omega, so body Y
    circles its cone axis (omega's direction) at ``|omega|``: the rate P2's table 4
    prints (P2 §2: "knowing the position of the Y_c axis at every moment").
    """
    return np.linalg.norm(np.asarray(omega, float), axis=-1)


def precession_rate_regular(omega_n, omega_y, mu):
    """Regular-precession rate of body Y about K, ``|K|/Ix``, for an axisymmetric body.

    ``psi' = sqrt(omega_n^2 + ((1 + mu) omega_y)^2)`` with ``Ix = Iz`` and
    ``mu = (Iy - Iz)/Ix``, in the units of ``omega_n``, ``omega_y``.  It equals
    ``omega_n / sin(alpha_k)`` with ``tan(alpha_k) = omega_n / ((1 + mu) omega_y)``
    (``omega = psi' K + phi' Y``, P2 fig. 12, with ``phi' = -mu omega_y``).

    References
    ----------
    Landau & Lifshitz, *Mechanics*, §33 (free symmetric top, ``Omega_pr = M/I_1``);
    P2 fig. 12.
    """
    return np.hypot(omega_n, (1.0 + np.asarray(mu, float)) * omega_y)


def _samples(x, cov, n_mc, rng):
    if n_mc <= 0:
        return np.asarray(x, float)[None]
    draws = rng.multivariate_normal(np.asarray(x, float), cov, size=n_mc, method="eigh")
    return np.concatenate([np.asarray(x, float)[None], draws])


def _angle(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1))


@dataclass(frozen=True)
class Estimate:
    """A quantity derived from fitted parameters, with its Monte Carlo spread.

    Attributes
    ----------
    value : float
        At the fitted parameters.
    mean, sigma : float
        Mean and standard deviation (ddof 1) over draws of the parameters from
        N(x, cov) (P2: "assuming a normal distribution"); ``mean = value`` and
        ``sigma`` NaN without draws.
    """

    value: float
    mean: float
    sigma: float


@dataclass(frozen=True, repr=False)
class Precession:
    """P2 table 4 for one interval: the precession cone of body Y and the inertia ratio.

    Attributes
    ----------
    K_inertial : (3,) array
        Cone axis = angular-momentum direction, GCRS (unit).
    alpha_k_deg : Estimate
        Cone half-angle used for mu [deg] (inertial cone; Euler: mean nutation).
    alpha_k_inertial_deg : Estimate
        Half-angle of Y's cone in inertial axes [deg].
    precession_rate_deg_s : Estimate
        Ours: inertial rate of Y about K [deg/s] (Euler: mean rate of the
        precession angle about H; constant omega: = ``|omega|``).
    precession_rate_p2_definition_deg_s : Estimate
        P2's definition, ``|omega|`` [deg/s] (Euler: interval mean of ``|omega(t)|``);
        see :func:`precession_rate_p2_definition`.
    epsilon_deg : Estimate
        Angle between K and the Sun [deg].
    mu_p2_formula : Estimate
        P2's printed ``1 - (omega_n/omega_y) ctg(alpha_k)`` [1].
    mu_precession : Estimate
        ``(omega_n/omega_y) ctg(alpha_k) - 1 = (Iy - Iz)/Ix`` for regular precession [1].
    y_O2, y_I : (M, 3) arrays
        Body Y axis on ``dense.t`` in O2 (hodograph, P2 fig. 11) and in GCRS.
    dense : Geometry
        The grid over the interval (epoch t0) the cone was taken on.
    alpha_k_O2_windows_deg, mu_p2_formula_O2_windows : Estimate or None
        Constant-omega model only: from cones of Y in O2 over windows of two spin
        periods (a diagnostic, see the module docstring).
    mu_fit : Estimate or None
        Euler model only: the fitted mu.
    """

    K_inertial: np.ndarray
    alpha_k_deg: Estimate
    alpha_k_inertial_deg: Estimate
    precession_rate_deg_s: Estimate
    precession_rate_p2_definition_deg_s: Estimate
    epsilon_deg: Estimate
    mu_p2_formula: Estimate
    mu_precession: Estimate
    y_O2: np.ndarray
    y_I: np.ndarray
    dense: Geometry
    alpha_k_O2_windows_deg: Estimate | None = None
    mu_p2_formula_O2_windows: Estimate | None = None
    mu_fit: Estimate | None = None

    def __repr__(self):
        def est(e, nd):
            return f"{e.value:.{nd}f}+-{e.sigma:.{nd}f}"

        return (
            f"Precession(alpha_k={est(self.alpha_k_deg, 2)} deg, "
            f"rate={est(self.precession_rate_deg_s, 3)} deg/s "
            f"(P2's |omega|: {est(self.precession_rate_p2_definition_deg_s, 3)}), "
            f"epsilon={est(self.epsilon_deg, 1)} deg, "
            f"mu_precession={self.mu_precession.mean:.3f}+-{self.mu_precession.sigma:.3f})"
        )


def _summary(values):
    """:class:`Estimate` of a 1-D sample whose row 0 is the estimate and the rest MC draws."""
    v = np.asarray(values, float)
    if len(v) == 1:
        return Estimate(float(v[0]), float(v[0]), float("nan"))
    return Estimate(float(v[0]), float(np.mean(v[1:])), float(np.std(v[1:], ddof=1)))


def precession(fit, *, n_mc=200, seed=0, n_samples=600):
    """Precession analysis (P2 table 4) of one fitted interval.

    Parameters
    ----------
    fit : IntervalFit
        From :func:`aocs_lib.telemetry.fit.fit_interval`.
    n_mc : int
        Monte Carlo draws from N(x, cov) for the means and sigmas.
    seed : int
        Seed of the draws.
    n_samples : int
        Points of the regular grid over the interval the cone is taken on.

    Returns
    -------
    Precession
    """
    dense = dense_geometry(fit.data, n_samples)
    x, cov = fit.result.x, fit.result.cov
    if fit.model == "euler":
        return precession_euler(fit.problem, x, cov, dense, n_mc, seed)
    return precession_constant_omega(fit.problem, x, cov, dense, n_mc, seed)


def precession_constant_omega(prob, x, cov, dense, n_mc=200, seed=0):
    """Table 4 for a constant-omega fit: the inertial cone of Y (see the module docstring).

    Parameters
    ----------
    prob : fit.Problem (kind "p2" or "free")
    x, cov : fitted parameters and their covariance
    dense : geometry.Geometry on a dense grid over the interval (epoch t0)
    n_mc : int
        Monte Carlo draws from N(x, cov) for the mean and sigma (P2: "assuming
        a normal distribution").
    """
    from aocs_lib.telemetry.fit import initial_attitude

    rng = np.random.default_rng(seed)
    X = _samples(x, cov, n_mc, rng)
    omega = np.radians(X[:, :3])
    A0 = initial_attitude(prob, X)
    A = constant_omega_attitude(omega, A0, dense.t)  # (P, M, 3, 3)
    y_I = A[:, :, 1, :]
    y_O2 = np.einsum("mij,pmj->pmi", dense.A_O2I, y_I)
    alpha_o2, rate_i, alpha_i, k_i = [], [], [], []
    for p in range(len(X)):
        window = 2 * 2 * np.pi / max(np.linalg.norm(omega[p]), 1e-4)  # two spin periods
        a, _ = windowed_cone(y_O2[p], dense.t, window)
        alpha_o2.append(a)
        K, a_i, r = cone_fit(y_I[p], dense.t)
        alpha_i.append(a_i)
        rate_i.append(r)
        k_i.append(K)
    k_i = np.array(k_i)
    wn = np.hypot(omega[:, 0], omega[:, 2])
    wy = omega[:, 1]
    alpha_o2 = np.array(alpha_o2)
    alpha_i = np.array(alpha_i)
    eps = _angle(k_i, dense.sun_I[0][None])
    return Precession(
        K_inertial=k_i[0],
        alpha_k_deg=_summary(np.degrees(alpha_i)),
        alpha_k_inertial_deg=_summary(np.degrees(alpha_i)),
        precession_rate_deg_s=_summary(np.degrees(np.abs(rate_i))),
        precession_rate_p2_definition_deg_s=_summary(
            np.degrees(precession_rate_p2_definition(omega))
        ),
        epsilon_deg=_summary(np.degrees(eps)),
        mu_p2_formula=_summary(mu_p2_formula(wn, wy, alpha_i)),
        mu_precession=_summary(mu_precession(wn, wy, alpha_i)),
        y_O2=y_O2[0],
        y_I=y_I[0],
        dense=dense,
        alpha_k_O2_windows_deg=_summary(np.degrees(alpha_o2)),
        mu_p2_formula_O2_windows=_summary(mu_p2_formula(wn, wy, alpha_o2)),
    )


def precession_euler(prob, x, cov, dense, n_mc=200, seed=0):
    """Table 4 for a torque-free Euler fit: K = angular momentum, mu fitted.

    Parameters as :func:`precession_constant_omega` (``prob`` of kind "euler").
    """
    from aocs_lib.telemetry.fit import initial_attitude
    from aocs_lib.telemetry.models import euler_attitude

    rng = np.random.default_rng(seed)
    X = _samples(x, cov, n_mc, rng)
    X[:, 5:7] = np.clip(X[:, 5:7], [1e-4, 0.2], None)
    omega0 = np.radians(X[:, :3])
    inertia = inertia_from_ratios(X[:, 5], X[:, 6])
    w, theta, _, psi = euler_motion(omega0, inertia, dense.t, prob.step_s)
    A0 = initial_attitude(prob, X)
    h_B0 = inertia * omega0
    h_I = np.einsum("pji,pj->pi", A0, h_B0)
    h_I /= np.linalg.norm(h_I, axis=1, keepdims=True)
    alpha_k = theta.mean(axis=1)
    rate = psi[:, -1] / dense.t[-1]
    wn = np.hypot(w[..., 0], w[..., 2]).mean(axis=1)
    wy = w[..., 1].mean(axis=1)
    eps = _angle(h_I, dense.sun_I[0][None])
    A, _ = euler_attitude(omega0[:1], inertia[:1], A0[:1], dense.t, prob.step_s)
    y_I = A[0, :, 1, :]
    return Precession(
        K_inertial=h_I[0],
        alpha_k_deg=_summary(np.degrees(alpha_k)),
        alpha_k_inertial_deg=_summary(np.degrees(alpha_k)),
        precession_rate_deg_s=_summary(np.degrees(rate)),
        precession_rate_p2_definition_deg_s=_summary(
            np.degrees(precession_rate_p2_definition(w).mean(axis=1))
        ),
        epsilon_deg=_summary(np.degrees(eps)),
        mu_p2_formula=_summary(mu_p2_formula(wn, wy, alpha_k)),
        mu_precession=_summary(mu_precession(wn, wy, alpha_k)),
        y_O2=np.einsum("mij,mj->mi", dense.A_O2I, y_I),
        y_I=y_I,
        dense=dense,
        mu_fit=_summary(X[:, 5]),
    )
